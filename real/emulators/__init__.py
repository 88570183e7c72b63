"""Emulators of the hardware the robot-side PC talks to, so its drivers run end to end with no hardware."""
