"""handtrack.imaging"""
