#!/usr/bin/env bash
# Runs a vhmmt study on a Slurm cluster: an array job of N shards, then a merge job that starts
# when every shard has succeeded and writes OUT/report.html.
#   tools/slurm/submit_study.sh STUDY.yaml OUT N [--cpus C] [--wait] [-- extra sbatch options]
# OUT must be on a file system every node sees. VHMMT (default: build/bin/vhmmt of this tree)
# is the program the jobs run; it is exported to them.
set -euo pipefail
usage() { echo "usage: $0 STUDY.yaml OUT N [--cpus C] [--wait] [-- sbatch options]" >&2; exit 2; }
[ $# -ge 3 ] || usage
STUDY=$(realpath "$1") OUT=$(realpath -m "$2") N=$3; shift 3
[[ "$N" =~ ^[1-9][0-9]*$ ]] || usage
CPUS=1 WAIT=() EXTRA=()
while [ $# -gt 0 ]; do
  case "$1" in
    --cpus) CPUS=$2; shift 2 ;;
    --wait) WAIT=(--wait); shift ;;
    --) shift; EXTRA=("$@"); break ;;
    *) usage ;;
  esac
done
HERE=$(cd "$(dirname "$0")" && pwd)
export VHMMT=${VHMMT:-$(realpath "$HERE/../../build/bin/vhmmt")}
[ -x "$VHMMT" ] || { echo "$0: no vhmmt program at $VHMMT (set VHMMT)" >&2; exit 2; }
mkdir -p "$OUT/shards" "$OUT/slurm"
cd "$OUT/slurm"
ARRAY=$(sbatch --parsable --export=ALL --array=1-"$N" --cpus-per-task="$CPUS" "${EXTRA[@]}" \
        "$HERE/study_shard.sbatch" "$STUDY" "$OUT" "$N")
ARRAY=${ARRAY%%;*}
echo "array job $ARRAY: $N shards of $STUDY"
MERGE=$(sbatch --parsable --export=ALL --dependency=afterok:"$ARRAY" "${WAIT[@]}" "${EXTRA[@]}" \
        "$HERE/study_merge.sbatch" "$OUT")
echo "merge job ${MERGE%%;*}: $OUT/report.html"
