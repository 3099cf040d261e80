"""The Uicker-Kahn closed form of H: derivation (sympy), code generation, a per-robot cache."""
