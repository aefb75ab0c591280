#!/usr/bin/env bash
# The README's service examples, in order, against a running `weldforce serve` or `weldforce demo`.
# The README shows this file verbatim and tests/readme_examples.rs runs it against both.
#   TOKEN=$(weldforce token create --scope admin) bash examples/readme.sh
# Needs curl; WELDFORCE_URL defaults to http://127.0.0.1:8080.
set -euo pipefail
cd "$(dirname "$0")/.." # the example files are named from the repository's root
WELDFORCE_URL="${WELDFORCE_URL:-http://127.0.0.1:8080}"
: "${TOKEN:?set TOKEN to an admin token: TOKEN=\$(weldforce token create --scope admin)}"
AUTH="Authorization: Bearer $TOKEN"
# A section the demo network does not have: created here, so the steps run on both.
SECTION=A2-km10

# The job_id of an upload's answer (on stdin).
job_id() { sed -n 's/.*"job_id":"\([^"]*\)".*/\1/p'; }

# Polls a job until it has finished (at most 2 minutes), prints it, fails if it failed.
wait_for_job() {
  for _ in $(seq 600); do
    job=$(curl -sS --fail-with-body -H "$AUTH" "$WELDFORCE_URL/api/v1/jobs/$1")
    case "$job" in
      *'"status":"succeeded"'*) echo "$job" && return ;;
      *'"status":"failed"'*) echo "$job" && return 1 ;;
    esac
    sleep 0.2
  done
  echo "job $1 did not finish within 2 minutes" >&2
  return 1
}

echo "## create the section $SECTION (skipped when it exists: the script can run again)"
if ! curl -sf -o /dev/null -H "$AUTH" "$WELDFORCE_URL/api/v1/sections/$SECTION"; then
  curl -sS --fail-with-body -H "$AUTH" -H 'content-type: application/json' \
    -d '{"section_id":"A2-km10","name":"Utrecht–Arnhem","line_speed_kmh":140,"rail":"54E1"}' \
    "$WELDFORCE_URL/api/v1/sections"
  echo
fi

echo '## upload the 2025 campaign, a JSON batch of 4 welds: 202 {"job_id": ...}'
answer=$(curl -sS --fail-with-body -H "$AUTH" -H 'content-type: application/json' \
  --data-binary @examples/batch.json "$WELDFORCE_URL/api/v1/sections/$SECTION/measurements")
echo "$answer"
wait_for_job "$(job_id <<<"$answer")"

echo '## upload the 2026 re-measurement of 2 welds, a CSV batch (one row per sample)'
answer=$(curl -sS --fail-with-body -H "$AUTH" -H 'content-type: text/csv' \
  --data-binary @examples/batch.csv "$WELDFORCE_URL/api/v1/sections/$SECTION/measurements")
echo "$answer"
wait_for_job "$(job_id <<<"$answer")"

echo '## upload one RAILPROF export, its metadata in the query string'
answer=$(curl -sS --fail-with-body -H "$AUTH" -H 'content-type: text/plain' \
  --data-binary @examples/weld-railprof.txt \
  "$WELDFORCE_URL/api/v1/sections/$SECTION/measurements?measurement_id=m-2026-03-10-km10.301-L&weld_id=km10.301-L&measured_at=2026-03-10T10:14:00Z&position_km=10.301&rail_side=left")
echo "$answer"
wait_for_job "$(job_id <<<"$answer")"

echo '## one measurement: geometry metrics, QI and the forces per speed and direction'
curl -sS --fail-with-body -H "$AUTH" "$WELDFORCE_URL/api/v1/measurements/m-2026-03-10-km10.148-R"
echo

echo '## the maintenance list at the line speed, largest force first'
curl -sS --fail-with-body -H "$AUTH" \
  "$WELDFORCE_URL/api/v1/sections/$SECTION/welds?sort=-max_abs_force_kn&limit=20"
echo

echo '## only the welds over the QI limit (QI > 1)'
curl -sS --fail-with-body -H "$AUTH" "$WELDFORCE_URL/api/v1/sections/$SECTION/welds?qi_gt=1"
echo

echo '## welds at intervention or immediate level, most urgent first'
curl -sS --fail-with-body -H "$AUTH" \
  "$WELDFORCE_URL/api/v1/sections/$SECTION/welds?level=intervention,immediate&sort=-level"
echo

echo '## one weld over time: its measurements, rates per year and projected level dates'
curl -sS --fail-with-body -H "$AUTH" "$WELDFORCE_URL/api/v1/sections/$SECTION/welds/km10.112-L"
echo

echo '## welds whose trend crosses intervention within a year of the 2026 campaign'
curl -sS --fail-with-body -H "$AUTH" \
  "$WELDFORCE_URL/api/v1/sections/$SECTION/welds?reaching_level=intervention&within_days=365&as_of=2026-03-10"
echo

echo '## the work list as CSV: every weld from alert up, most urgent first'
curl -sS --fail-with-body -H "$AUTH" \
  "$WELDFORCE_URL/api/v1/sections/$SECTION/welds.csv?level=alert,intervention,immediate&sort=-level"

echo '## the section statistics: lognormal fits and the regression F = γ·V·θ'
curl -sS --fail-with-body -H "$AUTH" "$WELDFORCE_URL/api/v1/sections/$SECTION/statistics"
echo

echo '## export every measurement of the section at the line speed as CSV'
curl -sS --fail-with-body -H "$AUTH" \
  "$WELDFORCE_URL/api/v1/export/welds.csv?section_id=$SECTION&measurements=all&speed_kmh=140"

echo "## the section on the dashboard: $WELDFORCE_URL/dashboard/sections/$SECTION"
