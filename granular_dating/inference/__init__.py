"""Dating as inference: the parameter table, priors, the likelihood, the sampler and its parts
(modes, moves, convergence, checkpoint, batches); :func:`granular_dating.fitting.fit` drives them.
"""
