"""The ZeroMQ bridge: wire protocol, robot-side server with its drivers, and the client the grasp loop drives."""
