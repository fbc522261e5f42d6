"""Recording and bags, for whoever keeps or reads a run: pgbox-record, reading bags back without rclpy, and repairing a bag a killed recorder left."""
