"""handtrack.cloud"""
