"""Experiments: a case becomes runs and metric records (cases.py), and the engines of the
compare, sweep and tune commands built on that."""
