"""Command-line tools around the graph: bringup, recorder, bag report, DDS check."""
