# SLURM profile with a GPU for training and embedding: profiles/slurm plus one GPU
# (gres gpu:1) for train_symcl, train_symml and embed, which use CUDA when present
# (train.device: auto). Keep the rest identical to profiles/slurm/config.yaml
# (tests/test_slurm.py checks it). See docs/cluster.md.
#   snakemake --workflow-profile profiles/slurm-gpu --configfile config/paper.yaml -- TARGET
# Sites that name GPU types: gres: "gpu:a100:1"; sites that want --gpus instead of
# --gres: replace gres by gpu: 1 (and gpu_model: a100).
executor: slurm
jobs: 200                      # SLURM jobs queued or running at once
max-jobs-per-second: 5         # sbatch rate
max-status-checks-per-second: 1
local-cores: 1                 # the localrules (dataset index, status tables) run beside Snakemake
cores: 8                       # the most CPUs one SLURM job asks for (caps group jobs and threads)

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

# Threads per rule (the scripts pass them to partsym as n_jobs / torch threads).
set-threads:
  sample: 1
  patches: 2
  views: 2
  icp: 4
  parts: 2
  train_symcl: 8
  train_symml: 8
  untrained_model: 1
  embed: 8
  cluster: 1
  verify: 4
  grow: 4

set-resources:
  # Paper scale, wall on the threads above: sample ~5 s, patches ~30 s, views ~15 s,
  # icp ~30 s per shape (docs/cluster.md); limits are ~10x that, doubled on the retry.
  sample:
    mem_mb: 2000
    runtime: "5 * attempt"
  patches:
    mem_mb: "6000 * attempt"
    runtime: "10 * attempt"
  views:
    mem_mb: "4000 * attempt"
    runtime: "5 * attempt"
  icp:
    mem_mb: 2000
    runtime: "10 * attempt"
  parts:
    mem_mb: 2000
    runtime: "20 * attempt"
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
    runtime: "20 * attempt"
    gres: "gpu:1"
  cluster:
    mem_mb: "16000 * attempt"  # 10 240 x 10 240 precomputed distances at paper scale
    runtime: "30 * attempt"
  verify:
    mem_mb: "8000 * attempt"
    runtime: "60 * attempt"
  grow:
    mem_mb: "8000 * attempt"
    runtime: "60 * attempt"

# The per-shape stages of a shape run in one SLURM job, and several shapes share it:
# one job holds up to 8 shapes' chains (sample -> patches -> views -> icp; ~1-2 min of
# work each at paper scale on the 8 cores) instead of thousands of sub-minute jobs.
# A group job asks for at most `cores` CPUs, the largest memory of a layer of jobs
# that run side by side, and the sum of its layers' runtimes.
groups:
  sample: shape
  patches: shape
  views: shape
  icp: shape
  parts: annotate
group-components:
  shape: 8
  annotate: 32
