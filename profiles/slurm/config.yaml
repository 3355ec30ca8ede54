# SLURM profile (snakemake-executor-plugin-slurm, Snakemake 8/9), see docs/cluster.md.
#   pip install -e '.[cluster]'
#   snakemake --workflow-profile profiles/slurm --configfile config/paper.yaml -- results/paper/icp_chair.csv
# Give it as --workflow-profile (not --profile): a workflow profile replaces the local
# profiles/default, which would otherwise be applied on top (cores: 2, latency-wait: 5).
# A site profile with the account/partition may still come with --profile, as long as it
# sets no default-resources (those of this file win, key by key); or export
# SBATCH_PARTITION / SBATCH_ACCOUNT, which sbatch reads when no -p / -A is given.
# Resources below are sized for config/paper.yaml (2^16 points, 2^11 centres, 5 sizes);
# the default config needs far less (docs/cluster.md has both).  A GPU for training and
# embedding: use profiles/slurm-gpu instead (this file plus the GPU lines).
executor: slurm
jobs: 200                      # SLURM jobs queued or running at once
max-jobs-per-second: 5         # sbatch rate
max-status-checks-per-second: 1
local-cores: 1                 # the localrules (dataset index, status tables) run beside Snakemake
cores: 8                       # the most CPUs one SLURM job asks for (caps threads)

rerun-incomplete: true         # a killed job's output is removed and redone; ICP keeps its .partial.zarr
keep-going: true               # one failed shape does not stop the others
latency-wait: 60               # shared file systems: wait for outputs written on a compute node
retries: 1                     # a job that hit its time or memory limit is retried once, larger
printshellcmds: true
show-failed-logs: true

default-resources:
  # Uncomment and name your partition (and account, if your site needs one);
  # left out, sbatch uses the cluster's default partition.
  # slurm_partition: "compute"
  # slurm_account: "myproject"
  mem_mb: 2000
  runtime: "30 * attempt"      # minutes

# Threads per rule (the scripts pass them to partsym as worker processes, n_jobs or
# torch threads). The per-shape stages run one job per batch of
# batching.shapes_per_job (50) shapes, detection per batch of
# batching.detect_shapes_per_job (10) test shapes, so each SLURM job is minutes to
# hours of work rather than seconds (docs/cluster.md).
set-threads:
  sample: 4
  patches: 8
  views: 8
  icp: 8
  parts: 8
  train_symcl: 8
  train_symml: 8
  untrained_model: 1
  embed: 4
  cluster: 2
  verify: 8
  grow: 8

set-resources:
  # Paper scale, per shape: sample ~5 s, patches ~55 s CPU (1-2 GB per process),
  # views ~12 s CPU, icp ~95 s CPU (docs/cluster.md). Limits are for a full batch,
  # a few times the estimate, doubled on the retry.
  sample:
    mem_mb: 4000
    runtime: "20 * attempt"
  patches:
    mem_mb: "16000 * attempt"
    runtime: "60 * attempt"
  views:
    mem_mb: "8000 * attempt"
    runtime: "20 * attempt"
  icp:
    mem_mb: 4000
    runtime: "120 * attempt"
  parts:
    mem_mb: 4000
    runtime: "120 * attempt"
  train_symcl:
    mem_mb: 32000
    runtime: "2880 * attempt"  # 48 h on CPU; with a GPU (profiles/slurm-gpu) far less
  train_symml:
    mem_mb: 32000
    runtime: "2880 * attempt"
  untrained_model:
    mem_mb: 2000
    runtime: 10
  embed:
    mem_mb: "8000 * attempt"
    runtime: "600 * attempt"   # ~20 min CPU per shape with the paper encoder
  cluster:
    mem_mb: "32000 * attempt"  # 10 240 x 10 240 precomputed distances per worker at paper scale
    runtime: "120 * attempt"
  verify:
    mem_mb: "8000 * attempt"
    runtime: "300 * attempt"
  grow:
    mem_mb: "8000 * attempt"
    runtime: "300 * attempt"
