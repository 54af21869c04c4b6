"""The cell's camera: the twin's picture rendered, through the lens and the light
(:mod:`twin.sim.optics`), the parts' edges drawn with their pixels' area coverage
(:mod:`twin.sim.imaging`), as :class:`twin.sim.cell.Cell`'s part."""

from __future__ import annotations

import numpy as np

from control.errors import TwincellError
from twin.sim.bullet import pb
from twin.sim.imaging import area_edges, silhouette_px
from twin.sim.optics import CameraOptics
from vision.camera import CameraModel


class _CellCamera:
    """Cell's part: see its module."""

    def render(self) -> np.ndarray:
        """The scene's camera image now, (height, width, 3) uint8 RGB (PyBullet's
        TinyRenderer, so it works headless; ``samples_per_px`` squared samples a pixel;
        unless the camera is ``ideal``: the belt's texture, with ``area_edges`` the
        present part's edge pixels their area's share, then the calibrated lens's
        distortion, the light, the lens's blur and the sensor's noise: see the camera's
        settings and :mod:`twin.sim.optics`)."""
        cam = self.scene.camera
        if cam is None:
            raise TwincellError(f"{self.scene.path}: the scene has no [camera]")
        cid = self.cid
        body, joint = (self.arm, 0) if self._rail else (self.conveyor, 0)
        q7 = pb.getJointState(body, joint, physicsClientId=cid)[0]
        self.place_parts(q7)
        eye, target, up = cam.view_m()
        view = pb.computeViewMatrix(eye, target, up, physicsClientId=cid)
        proj = pb.computeProjectionMatrixFOV(
            cam.fov_deg, cam.width_px / cam.height_px, 0.01, 10.0, physicsClientId=cid
        )
        n = cam.samples_per_px
        w, h = cam.width_px * n, cam.height_px * n
        _, _, rgba, _, seg = pb.getCameraImage(
            w, h, view, proj, renderer=pb.ER_TINY_RENDERER, physicsClientId=cid
        )
        img = np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4)[:, :, :3]
        if n == 1:
            img = img.copy()
        else:
            # each pixel the mean of its n x n samples (the same field of view: the
            # blocks' centres are the pixels' centres), rounded to the sensor's 8 bits
            blocks = img.reshape(cam.height_px, n, cam.width_px, n, 3).astype(np.float32)
            img = np.rint(blocks.mean(axis=(1, 3))).astype(np.uint8)
        self._pictures += 1
        if cam.ideal:
            return img
        ids = np.asarray(seg).reshape(cam.height_px, n, cam.width_px, n)
        optics = self._optics_for((eye, target, up))
        if self.conveyor is not None:
            img = optics.textured(img, (ids == self.conveyor).all(axis=(1, 3)), q7)
        i = self.present_part
        if i is not None and cam.part_highlight > 0.0:
            body, _, _ = self._parts[i]
            outline = self._outlines[i]  # (a part made while running: its bottom's plane)
            top = self._part_at(i, q7)[2] + (outline[1] if outline is not None else 0.0)
            img = optics.highlighted(img, (ids == body).all(axis=(1, 3)), top)
        if cam.area_edges and i is not None and self._outlines[i] is not None:
            img = self._area_edges(img, ids, i, q7, optics.ideal)
        return optics.after_edges(img, self._pictures)

    def _optics_for(self, view) -> CameraOptics:
        """The camera's optics for the render's ``view`` (made once)."""
        if self._optics is None or self._optics[0] != view:
            cam = self.scene.camera
            size = (cam.width_px, cam.height_px)
            ideal = CameraModel.look_at(*view, cam.fov_deg, size, cam.samples_per_px)
            z = self.scene.parts[0].position_m[2] if self.scene.parts else 0.0
            self._optics = (view, CameraOptics(cam, ideal, z, self._c))
        return self._optics[1]

    def _area_edges(
        self, img: np.ndarray, ids: np.ndarray, i: int, q7: float, camera: CameraModel
    ) -> np.ndarray:
        """The render ``img`` with part ``i``'s edge pixels their exact area share
        (:mod:`twin.sim.imaging`); ``ids``: the renderer's object of each sample (H, n,
        W, n); ``camera``: the render's pinhole."""
        polygon, thickness = self._outlines[i]
        body, _, yaw = self._parts[i]
        shape = silhouette_px(polygon, thickness, self._part_at(i, q7), yaw, camera)
        part_px = (ids == body).all(axis=(1, 3))
        # (anything but the part, the belt and the background: the arm)
        ours = [-1, body] + ([] if self.conveyor is None else [self.conveyor])
        other_px = (~np.isin(ids, ours)).any(axis=(1, 3))
        return area_edges(img, part_px, other_px, shape)
