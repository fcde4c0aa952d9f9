"""handtrack.fit"""
