"""The search model (stage 1 of the core): camera footprint and P_D, the belief over a
moving target, looks, and the evaluators of the detection probability J."""
