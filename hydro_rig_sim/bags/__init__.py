"""rosbag2 (v9, MCAP) support: offline bags, datasets, live recording, plotting."""
