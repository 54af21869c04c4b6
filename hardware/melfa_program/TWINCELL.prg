' TWINCELL.prg: hands the RV-2FB-D to the PC for real-time joint control (MXT mode).
' Load it into the CR750-D with RT ToolBox3, select it, put the controller in AUTOMATIC
' mode with the servo on, and start it; then start twincell on the PC. The PC sends one
' 196-byte packet every 7.1 ms (SPEC section 8); the command 255 it sends at the end (or
' a lost link) ends the Mxt statement and the program.
'
' The Ethernet device opened below must be the line to the PC: in the controller's
' Ethernet parameters, the device for "ENET:1" points at the PC's address with the real-
' time port (see the CR750 Ethernet manual for your software version).
Open "ENET:1" As #1        ' the line to the PC
Mxt 1, 1, 10               ' file 1, mode 1 = joint targets, 10 ms filter
Close #1
Hlt
End
