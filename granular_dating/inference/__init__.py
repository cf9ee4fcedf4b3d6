"""Dating as inference: the parameter table, priors, likelihood, the sampler and its parts, and
fit().
"""
