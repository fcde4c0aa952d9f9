"""handtrack.render"""
