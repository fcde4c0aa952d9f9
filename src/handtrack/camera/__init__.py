"""handtrack.camera"""
