"""Finite-element layer: laminate, mesh, MIN3 element kernels, assembly, nonlinear forces."""
