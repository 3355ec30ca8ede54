# Local default profile: `snakemake --profile profiles/default TARGET`.
cores: 2
rerun-incomplete: true
printshellcmds: true
keep-going: true
show-failed-logs: true
latency-wait: 5
