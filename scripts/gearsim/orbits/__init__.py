"""Periodic orbits of the Poincaré map and their branches: Newton shooting on Pᵏ(x) = x
through the FMU (:mod:`.shooting`), Floquet multipliers and the bifurcation test functions
(:mod:`.bifurcations`), pseudo-arclength continuation with event location and branch
switching at period doublings (:mod:`.continuation`)."""
