"""handtrack.stereo"""
