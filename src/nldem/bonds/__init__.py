"""Bonds: creation from a packing, areas/volumes/masses, and the non-local bond law."""
