"""Exact, deterministic references (furnace, nested quadrature, small test scenes).

Nothing here uses the Monte Carlo renderers or numba: plain numpy, with its own ray
casting and visibility tests, so that the references can check the renderers.
"""
