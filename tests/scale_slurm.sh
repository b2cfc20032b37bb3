#!/bin/sh
# The README's Slurm recipe (issue 20) on a one-node Slurm started here: slurmctld and slurmd on
# localhost (auth/none, a configuration in a temporary directory, ports of their own), the
# correspondence and the Gram shards as job arrays, the merge as a job depending on them; both
# daemons stopped after. Skips (exit 0, saying so) when Slurm is not installed or cannot start
# (e.g. no root for slurmd). Not part of make test (daemon start-up and the scheduler's polling
# make it 30-60 s): `make scale-slurm`. Usage: tests/scale_slurm.sh [SSM].
set -eu
skip() { echo "scale_slurm: skipped: $*"; exit 0; }
for c in slurmctld slurmd sbatch squeue sinfo; do
  command -v $c >/dev/null 2>&1 || [ -x /usr/sbin/$c ] || skip "Slurm is not installed (Debian: apt-get install slurm-wlm; no $c)"
done
PATH=$PATH:/usr/sbin
SSM=$(cd "$(dirname "${1:-${SSM:-build/ssm}}")" && pwd)/$(basename "${1:-${SSM:-build/ssm}}")
[ -x "$SSM" ] || { echo "scale_slurm: no ssm tool at $SSM" >&2; exit 1; }
W=$(mktemp -d /tmp/shapekit_slurm.XXXXXX)
CTLD=""; SLURMD=""
cleanup() {
  for p in $SLURMD $CTLD; do kill "$p" 2>/dev/null || true; done
  sleep 1
  for p in $SLURMD $CTLD; do kill -9 "$p" 2>/dev/null || true; done
  rm -rf "$W"
}
trap cleanup EXIT
cd "$W"
mkdir -p state spool
base=$(( 20000 + $$ % 20000 ))
cat > slurm.conf <<CONF
ClusterName=shapekit$$
SlurmctldHost=localhost(127.0.0.1)
SlurmctldPort=$base
SlurmdPort=$(( base + 1 ))
AuthType=auth/none
CredType=cred/none
SlurmUser=$(id -un)
StateSaveLocation=$W/state
SlurmdSpoolDir=$W/spool
SlurmctldPidFile=$W/slurmctld.pid
SlurmdPidFile=$W/slurmd.pid
SlurmctldLogFile=$W/slurmctld.log
SlurmdLogFile=$W/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SwitchType=switch/none
MpiDefault=none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
SchedulerParameters=sched_interval=1
NodeName=sk1 NodeHostname=$(hostname) NodeAddr=127.0.0.1 CPUs=$(nproc) State=UNKNOWN
PartitionName=scale Nodes=sk1 Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF=$W/slurm.conf
slurmctld -D -f "$W/slurm.conf" > ctld.out 2>&1 & CTLD=$!
slurmd -D -N sk1 -f "$W/slurm.conf" > slurmd.out 2>&1 & SLURMD=$!
i=0
until sinfo -h -o %T 2>/dev/null | grep -q idle; do
  i=$((i + 1))
  if [ $i -gt 30 ] || ! kill -0 $CTLD 2>/dev/null || ! kill -0 $SLURMD 2>/dev/null; then
    echo "scale_slurm: slurmctld / slurmd did not come up; their last log lines:"
    tail -n 5 slurmctld.log slurmd.log ctld.out slurmd.out 2>/dev/null || true
    skip "Slurm could not start on localhost here"
  fi
  sleep 1
done
t0=$(date +%s)
"$SSM" synth --kind bean --count 3 --seed 21 --spacing 2 --quiet --out pop
# --- the recipe (README, "Cohorts") ---
"$SSM" template --method naive --quiet --out T pop/*.nii.gz > /dev/null
ls pop/*.nii.gz > subjects.txt
n=$(wc -l < subjects.txt)
cat > corr.sh <<JOB
#!/bin/sh
f=\$(sed -n "\$((SLURM_ARRAY_TASK_ID + 1))p" subjects.txt)
n=\$(basename "\$f"); n=\${n%%.*}
exec "$SSM" correspond --method naive --template T --quiet --out "corr/\$n" "\$f"
JOB
P=2
cat > gram.sh <<JOB
#!/bin/sh
ls corr/*/*.vtk > shapes.txt.\$SLURM_ARRAY_TASK_ID
exec "$SSM" gram --reference "\$(head -n 1 shapes.txt.\$SLURM_ARRAY_TASK_ID)" --list shapes.txt.\$SLURM_ARRAY_TASK_ID --block \$SLURM_ARRAY_TASK_ID/$P --quiet --out shards/\$SLURM_ARRAY_TASK_ID.shard
JOB
mkdir -p shards logs
j1=$(sbatch --parsable --array=0-$((n - 1)) -o logs/corr_%a.out corr.sh)
j2=$(sbatch --parsable --dependency=afterok:$j1 --array=0-$((P - 1)) -o logs/gram_%a.out gram.sh)
sbatch --wait --dependency=afterok:$j2 -o logs/merge.out --wrap "\"$SSM\" model --merge --quiet --out model.ssm shards/*.shard" > /dev/null ||
  { echo "scale_slurm: the merge job failed or a dependency did not complete:"; tail -n 3 logs/* ; exit 1; }
# --- checks ---
[ -f model.ssm ] || { echo "scale_slurm: no model.ssm"; cat logs/*; exit 1; }
"$SSM" correspond --method naive --quiet --out all pop/*.nii.gz
for f in pop/*.nii.gz; do
  b=$(basename "$f" .nii.gz)
  cmp -s "all/$b.vtk" "corr/$b/$b.vtk" || { echo "scale_slurm: corr/$b/$b.vtk differs from the all-at-once run's"; exit 1; }
done
echo "scale_slurm: ok: $n subjects and $P shards as Slurm $(sinfo -V | awk '{print $2}') job arrays on localhost, outputs equal the all-at-once run's, $(( $(date +%s) - t0 )) s"
