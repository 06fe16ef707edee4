"""Catch-and-throw trajectory optimisation: multiple shooting, sequential QP with OSQP."""
