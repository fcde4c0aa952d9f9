"""handtrack.model"""
