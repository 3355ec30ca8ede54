#!/usr/bin/env bash
# Real SLURM test of the workflow (docs/cluster.md).
#
# Starts a one-node SLURM cluster on localhost (its own munged, slurmctld and slurmd,
# configuration, state and logs in a temporary folder; no accounting), runs a tiny
# workflow target through snakemake-executor-plugin-slurm with profiles/slurm, runs
# the same target locally, and compares the two: status tables equal, cached
# artefacts equal array by array. Stops the daemons it started on exit.
#
#   tests/slurm/run_slurm_test.sh            # from the repository root
#
# Exit status: 0 pass, 1 fail, 77 SLURM cannot be installed or its daemons cannot
# start here (one line on stderr says why).
# Environment: PARTSYM_SLURM_KEEP=1 keeps the temporary folder; PARTSYM_SLURM_INSTALL=0
# never runs apt-get; SNAKEMAKE / PYTHON override the venv's programs.

set -uo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/../.." && pwd)"
PYTHON="${PYTHON:-$REPO/.venv/bin/python}"
SNAKEMAKE="${SNAKEMAKE:-$REPO/.venv/bin/snakemake}"
START=$SECONDS

say() { echo "slurm-test: $*" >&2; }
skip() { echo "slurm-test: SKIP: $*" >&2; exit 77; }
fail() { echo "slurm-test: FAIL: $*" >&2; exit 1; }

[ -x "$SNAKEMAKE" ] || fail "no snakemake at $SNAKEMAKE"
"$PYTHON" -c "import snakemake_executor_plugin_slurm" 2>/dev/null \
  || fail "snakemake-executor-plugin-slurm is not installed (pip install -e '.[cluster]')"

# --- SLURM and munge: install only when missing ------------------------------------
need_install=0
for program in slurmctld slurmd sbatch squeue munged; do
  command -v "$program" >/dev/null 2>&1 || PATH="$PATH:/usr/sbin" command -v "$program" >/dev/null 2>&1 \
    || need_install=1
done
export PATH="$PATH:/usr/sbin"
if [ "$need_install" = 1 ]; then
  if [ "${PARTSYM_SLURM_INSTALL:-1}" = 0 ]; then
    skip "slurm-wlm/munge are not installed (PARTSYM_SLURM_INSTALL=0)"
  fi
  if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null 2>&1; then
    skip "slurm-wlm/munge are not installed and cannot be (needs root and apt-get)"
  fi
  say "installing slurm-wlm and munge with apt-get"
  # Package scripts must not start the system's daemons: this test runs its own.
  DEBIAN_FRONTEND=noninteractive RUNLEVEL=1 apt-get install -y --no-install-recommends \
    slurm-wlm munge >/dev/null 2>&1 \
    || { apt-get update >/dev/null 2>&1 && DEBIAN_FRONTEND=noninteractive RUNLEVEL=1 \
         apt-get install -y --no-install-recommends slurm-wlm munge >/dev/null 2>&1; } \
    || skip "apt-get could not install slurm-wlm and munge"
fi

# --- a temporary cluster -------------------------------------------------------------
TMP="$(mktemp -d /tmp/partsym-slurm.XXXXXX)"
chmod 755 "$TMP"
PIDS=()
cleanup() {
  local pid
  for pid in "${PIDS[@]}"; do
    kill "$pid" 2>/dev/null
  done
  for pid in "${PIDS[@]}"; do
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$pid" 2>/dev/null
  done
  if [ -f "$TMP/munge/munged.pid" ]; then
    kill "$(cat "$TMP/munge/munged.pid")" 2>/dev/null
  fi
  if [ "${PARTSYM_SLURM_KEEP:-0}" = 1 ]; then
    say "kept $TMP"
  else
    rm -rf "$TMP"
  fi
}
trap cleanup EXIT
trap 'exit 1' INT TERM

mkdir -p "$TMP/munge" "$TMP/state" "$TMP/spool" "$TMP/log" "$TMP/local" "$TMP/slurm"
chmod 700 "$TMP/munge"
head -c 1024 /dev/urandom >"$TMP/munge/munge.key"
chmod 400 "$TMP/munge/munge.key"
MUNGE_SOCKET="$TMP/munge/munge.socket"
munged --force --socket="$MUNGE_SOCKET" --key-file="$TMP/munge/munge.key" \
  --pid-file="$TMP/munge/munged.pid" --log-file="$TMP/log/munged.log" \
  --seed-file="$TMP/munge/munged.seed" 2>"$TMP/log/munged.err" \
  || skip "munged cannot start here: $(tail -n 1 "$TMP/log/munged.err" "$TMP/log/munged.log" 2>/dev/null | grep -v '^==' | tail -n 1)"

free_port() { "$PYTHON" -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
CTLD_PORT="$(free_port)"
SLURMD_PORT="$(free_port)"
NODE="$(hostname -s)"
CPUS="$(nproc)"
MEM_MB="$(awk '/MemAvailable/ {print int($2 / 1024 * 0.8)}' /proc/meminfo)"
PARTITION=partsymtest
export SLURM_CONF="$TMP/slurm.conf"
cat >"$SLURM_CONF" <<EOF
ClusterName=partsymtest
SlurmctldHost=$NODE(127.0.0.1)
SlurmctldPort=$CTLD_PORT
SlurmdPort=$SLURMD_PORT
SlurmUser=$(id -un)
SlurmdUser=$(id -un)
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$MUNGE_SOCKET
StateSaveLocation=$TMP/state
SlurmdSpoolDir=$TMP/spool
SlurmctldPidFile=$TMP/slurmctld.pid
SlurmdPidFile=$TMP/slurmd.pid
SlurmctldLogFile=$TMP/log/slurmctld.log
SlurmdLogFile=$TMP/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=$TMP/log/jobcomp.txt
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU_Memory
MpiDefault=none
ReturnToService=2
MinJobAge=600
InactiveLimit=0
KillWait=5
Waittime=0
NodeName=$NODE NodeAddr=127.0.0.1 CPUs=$CPUS RealMemory=$MEM_MB State=UNKNOWN
PartitionName=$PARTITION Nodes=$NODE Default=YES MaxTime=INFINITE State=UP
EOF

# Inside a job, the plugin's job step calls srun with every SLURM_* variable removed
# (SLURM_CONF too), so srun would look for /etc/slurm/slurm.conf. Rather than write
# there, put an srun first on PATH (jobs inherit it) that names this cluster's file.
mkdir -p "$TMP/bin"
printf '#!/bin/sh\nSLURM_CONF=%s exec %s "$@"\n' "$SLURM_CONF" "$(command -v srun)" >"$TMP/bin/srun"
chmod +x "$TMP/bin/srun"
export PATH="$TMP/bin:$PATH"

slurmctld -D -i -f "$SLURM_CONF" >"$TMP/log/slurmctld.out" 2>&1 &
PIDS+=($!)
slurmd -D -f "$SLURM_CONF" >"$TMP/log/slurmd.out" 2>&1 &
PIDS+=($!)

state=""
for _ in $(seq 60); do
  state="$(sinfo -h -p "$PARTITION" -o %T 2>/dev/null | head -n 1)"
  case "$state" in idle* | mix* | alloc*) break ;; esac
  for pid in "${PIDS[@]}"; do
    kill -0 "$pid" 2>/dev/null || {
      why="$(grep -h -i -E 'error|fatal' "$TMP"/log/slurm*.out "$TMP"/log/slurm*.log 2>/dev/null | tail -n 1)"
      skip "SLURM daemons cannot start here: ${why:-a daemon exited (see $TMP/log)}"
    }
  done
  sleep 0.5
done
case "$state" in
  idle* | mix* | alloc*) ;;
  *) skip "SLURM node did not come up within 30 s (state '${state:-none}')" ;;
esac
# A job must actually run (slurmstepd, credentials) before the workflow is tried.
probe="$(timeout 60 srun -N1 -n1 -t 1 echo partsym-probe 2>&1)"
[ "$probe" = partsym-probe ] || skip "SLURM cannot run a job here: $(echo "$probe" | tail -n 1)"
say "cluster up on $NODE ($CPUS CPUs, $MEM_MB MB) after $((SECONDS - START)) s"

# --- the workflow: the same tiny target locally and through SLURM ----------------------
RUN=slurmtest
TARGETS=("results/$RUN/patches_chair.csv" "results/$RUN/icp_chair.csv")
OVERLAY="$TMP/overlay.yaml"
# The tests' tiny config (tests/tiny_config.yaml, the `tiny_config` fixture) under its own run name.
"$PYTHON" - "$REPO/tests/tiny_config.yaml" "$OVERLAY" "$RUN" <<'EOF'
import sys
from pathlib import Path

import yaml

source, target, run = sys.argv[1:]
config = yaml.safe_load(Path(source).read_text())
config["run"] = run
Path(target).write_text(yaml.safe_dump(config, sort_keys=False))
EOF
[ -f "$OVERLAY" ] || fail "could not write the overlay from tests/tiny_config.yaml"

# The profile as shipped, with this cluster's partition, its CPU count as the largest
# job, and small memory requests (the shipped sizes are for the paper config).
"$PYTHON" - "$REPO/profiles/slurm/config.yaml" "$TMP/profile/config.yaml" "$PARTITION" "$CPUS" <<'EOF'
import sys
from pathlib import Path

import yaml

source, target, partition, cpus = sys.argv[1:]
profile = yaml.safe_load(Path(source).read_text())
profile["default-resources"]["slurm_partition"] = partition
profile["cores"] = min(int(cpus), profile.get("cores", 1))
for resources in profile.get("set-resources", {}).values():
    if "mem_mb" in resources:
        resources["mem_mb"] = 500
Path(target).parent.mkdir(parents=True, exist_ok=True)
Path(target).write_text(yaml.safe_dump(profile, sort_keys=False))
EOF
[ -f "$TMP/profile/config.yaml" ] || fail "could not derive the test profile"

# The local reference run goes alongside the SLURM run: the SLURM run mostly waits on
# submissions and status polls.
say "local run and SLURM run, side by side"
t0=$SECONDS
(cd "$TMP/local" && "$SNAKEMAKE" -s "$REPO/Snakefile" -d "$TMP/local" --cores 2 \
  "${TARGETS[@]}" --configfile "$OVERLAY") >"$TMP/log/local.log" 2>&1 &
local_pid=$!
(cd "$TMP/slurm" && "$SNAKEMAKE" -s "$REPO/Snakefile" -d "$TMP/slurm" \
  --workflow-profile "$TMP/profile" --slurm-status-command squeue \
  --slurm-init-seconds-before-status-checks 2 --slurm-keep-successful-logs \
  "${TARGETS[@]}" --configfile "$OVERLAY") >"$TMP/log/slurm.log" 2>&1
rc=$?
wait "$local_pid" || { tail -n 40 "$TMP/log/local.log" >&2; fail "the local run failed"; }
if [ "$rc" != 0 ]; then
  tail -n 60 "$TMP/log/slurm.log" >&2
  find "$TMP/slurm/.snakemake/slurm_logs" -name '*.log' -exec tail -n 20 {} + >&2 2>/dev/null
  fail "the SLURM run failed (rc $rc)"
fi
say "both runs done in $((SECONDS - t0)) s"

# --- did the jobs go through SLURM? -----------------------------------------------------
submitted="$(grep -c -E 'Job \S+ has been submitted with SLURM jobid' "$TMP/log/slurm.log")"
ran="$(grep -c 'JobState=COMPLETED' "$TMP/log/jobcomp.txt" 2>/dev/null)"
history="$(squeue -h --states=all -o '%i %j %T' 2>/dev/null | grep -c COMPLETED)"
logs="$(find "$TMP/slurm/.snakemake/slurm_logs" -name '*.log' 2>/dev/null | wc -l)"
say "SLURM: $submitted submissions, $ran completed jobs in the job log, $history in squeue, $logs job logs"
# At least the batch jobs; the dataset and table rules too unless they are localrules.
[ "$submitted" -ge 1 ] || fail "no SLURM submission in the Snakemake log"
[ "${ran:-0}" -ge "$submitted" ] || fail "slurmctld's job log records ${ran:-0} completed jobs, expected $submitted"
[ "$logs" -ge "$submitted" ] || fail "expected a .snakemake/slurm_logs file per SLURM job"
# The per-shape stages ran as batch jobs: a SLURM log for each rule's batch.
for rule in sample patches icp; do
  find "$TMP/slurm/.snakemake/slurm_logs" -path "*rule_$rule*" -name '*.log' | grep -q . \
    || fail "no SLURM log of a $rule batch job"
done

# --- same outputs ---------------------------------------------------------------------------
"$PYTHON" "$HERE/compare_outputs.py" "$TMP/local" "$TMP/slurm" "$RUN" || fail "outputs differ"
say "PASS in $((SECONDS - START)) s"
exit 0
