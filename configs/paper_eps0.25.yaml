# The paper's full-swarm case (Sec. "Numerical simulations of full swarms"), eps = 0.25.
n_agents: 150
a: 2.0
tau: 1.75
eps: 0.25
c_r: 0.0
dt: 0.01
t_end: 1000.0
seed: 0
