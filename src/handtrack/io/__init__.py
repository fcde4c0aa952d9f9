"""handtrack.io"""
