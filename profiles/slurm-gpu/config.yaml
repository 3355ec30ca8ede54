# SLURM profile with a GPU for training and embedding: profiles/slurm plus one GPU
# (gres gpu:1) for train_symcl, train_symml and embed, which use CUDA when present
# (train.device: auto). Keep the rest identical to profiles/slurm/config.yaml
# (tests/workflow/test_slurm.py checks it). See docs/cluster.md.
#   snakemake --workflow-profile profiles/slurm-gpu --configfile config/paper.yaml -- TARGET
# Sites that name GPU types: gres: "gpu:a100:1"; sites that want --gpus instead of
# --gres: replace gres by gpu: 1 (and gpu_model: a100).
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
  embed: 8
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
    runtime: "720 * attempt"   # 12 h with one GPU
    gres: "gpu:1"
  train_symml:
    mem_mb: 32000
    runtime: "720 * attempt"
    gres: "gpu:1"
  untrained_model:
    mem_mb: 2000
    runtime: 10
  embed:
    mem_mb: "8000 * attempt"
    runtime: "60 * attempt"
    gres: "gpu:1"
  cluster:
    mem_mb: "32000 * attempt"  # 10 240 x 10 240 precomputed distances per worker at paper scale
    runtime: "120 * attempt"
  verify:
    mem_mb: "8000 * attempt"
    runtime: "300 * attempt"
  grow:
    mem_mb: "8000 * attempt"
    runtime: "300 * attempt"
