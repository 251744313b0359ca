#!/usr/bin/env bash
# Work through a queue of training runs with N lanes (default 2), each a
# niced, single-threaded policy_train process. Queue file: one line per run,
# "<task> <space> <seed> <steps>"; a lane pops the first line under a lock,
# so lines can be appended or deleted while it runs. Logs: runs/policy/logs/.
# usage: policy_node/train_queue.sh QUEUE_FILE [LANES]
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
QUEUE="$(realpath "$1")"; LANES="${2:-2}"
LOGS="$ROOT/runs/policy/logs"; mkdir -p "$LOGS"
cd "$ROOT"
lane() {
  while true; do
    job="$(flock "$QUEUE.lock" bash -c 'line="$(head -n1 "$0")"; sed -i 1d "$0"; echo "$line"' "$QUEUE")"
    [[ -z "$job" ]] && break
    read -r task space seed steps <<<"$job"
    echo "$(date -u +%T) lane $1 start $job" >>"$LOGS/queue.log"
    nice -n 10 "$ROOT/.venv/bin/python" -m policy_node.cli --task "$task" --space "$space" --seed "$seed" --steps "$steps" \
      >"$LOGS/${task}_${space}_seed${seed}.log" 2>&1 \
      && echo "$(date -u +%T) lane $1 done $job" >>"$LOGS/queue.log" \
      || echo "$(date -u +%T) lane $1 FAILED $job" >>"$LOGS/queue.log"
  done
}
for i in $(seq 1 "$LANES"); do lane "$i" & done
wait
