# COCO's bbob suite through cocoex (pip install 'dreps-gym[coco]'): f1-f24, D = 2, 5, 10, instances 1-5
# (the instance is the run's seed), budget 1000 x D evaluations, start at COCO's initial solution (the
# origin) with sigma0 = 2 in every coordinate. COCO's observer writes OUT/exdata/<strategy>/...; compare
# strategies with cocopp, e.g.  python -m cocopp OUT/exdata/dreps-N20 OUT/exdata/cmaes-default
# The harness's own tables rank the policy mean (evaluated on an unobserved twin problem, not charged);
# COCO's data are the best sample so far of the charged evaluations.
# Targets: Delta f = 1e1 ... 1e-8 (one per decade) and 5 %, 1 %, 0.1 %, 0.01 % of f(x0) - f*.
#   python -m dreps_gym bench configs/bench_bbob.yaml --out runs/bench/bbob --no-tensorboard
# D = 20 (20000 evaluations per run): add 20 to dimensions.
name: bench_bbob
bbob: {functions: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24],
       dimensions: [2, 5, 10], instances: [1, 2, 3, 4, 5]}
budget_per_dim: 1000
strategies: standard
table_targets: ["Δf 1e+1", "Δf 1e-1", "Δf 1e-3", "Δf 1e-5", "Δf 1e-8", "5%", "1%", "0.1%"]
ecdf_targets: ["Δf 1e+1", "Δf 1e+0", "Δf 1e-1", "Δf 1e-2", "Δf 1e-3", "Δf 1e-4", "Δf 1e-5", "Δf 1e-6",
               "Δf 1e-7", "Δf 1e-8"]
