"""handtrack.synth"""
