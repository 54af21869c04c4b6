"""The cell drawn in a recording: the scene's entities (the belt, the parts, the path as
lines, the camera's frustum and calibration), the tool's trace in pieces, their colours
and stamps, as :class:`twin.recording.writer._Writer`'s part."""

from __future__ import annotations

from twin.recording.colours import _ORANGE, _colour, _stamp


class _Entities:
    """_Writer's part: see its module."""

    def cell(self, t_ns: int) -> None:
        """The cell's geometry: the arm's links, the belt, the parts, as triangle lists
        in their own frames (a viewer needs no URDF)."""
        m = self.m
        entities = [
            self._entity(
                t_ns,
                frame,
                ident,
                triangles=[
                    m.TriangleListPrimitive(
                        points=self._points(
                            [
                                (vertices[3 * i], vertices[3 * i + 1], vertices[3 * i + 2])
                                for i in faces
                            ]
                        ),
                        color=_colour(m, rgba),
                    )
                ],
            )
            for frame, ident, (vertices, faces), rgba in self.model.meshes
        ]
        update = m.SceneUpdate(entities=entities)
        self.statics.append(("cell", update, t_ns))
        for out in self.outs:
            out.cell.log(update, log_time=t_ns)
        if self.model.camera is not None:
            calibration = self._calibration(t_ns)
            self.statics.append(("calibration", calibration, t_ns))
            for out in self.outs:
                out.calibration.log(calibration, log_time=t_ns)

    def _lines(self, t_ns, frame, ident, points, rgba, loop=False) -> object:
        m = self.m
        kind = m.LinePrimitiveLineType.LineLoop if loop else m.LinePrimitiveLineType.LineStrip
        line = m.LinePrimitive(
            type=kind,
            thickness=2.0,
            scale_invariant=True,
            points=self._points(points),
            color=_colour(m, rgba),
        )
        return m.SceneUpdate(entities=[self._entity(t_ns, frame, ident, lines=[line])])

    def _entity(self, t_ns: int, frame: str, ident: str, **primitives) -> object:
        """A scene entity in ``frame``, locked to it, of these primitives."""
        return self.m.SceneEntity(
            timestamp=_stamp(t_ns), frame_id=frame, id=ident, frame_locked=True, **primitives
        )

    def _points(self, points) -> list:
        Point3 = self.m.Point3
        return [Point3(x=p[0], y=p[1], z=p[2]) for p in points]

    def _trace_piece(self, final: bool = False) -> None:
        if len(self.trace) < 2 or self.trace_start_ns is None:
            return
        self.trace_pieces += 1
        t_ns = self.trace_start_ns
        update = self._lines(t_ns, "path", f"trace-{self.trace_pieces}", self.trace, _ORANGE)
        for out in self.outs:
            out.trace.log(update, log_time=t_ns)
        self.trace = [] if final else [self.trace[-1]]
        self.trace_start_ns = None

    def _calibration(self, t_ns: int) -> object:
        _, _, K, dist, (w, h) = self.model.camera
        return self.m.CameraCalibration(
            timestamp=_stamp(t_ns),
            frame_id="camera",
            width=int(w),
            height=int(h),
            distortion_model="plumb_bob",
            D=list(dist),
            K=[float(v) for k in K for v in k],
            R=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            P=[float(v) for k in K for v in (*k, 0.0)],
        )
