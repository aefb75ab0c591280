openapi: 3.1.0
info:
  title: weldforce
  version: 0.1.0
  summary: Dynamic wheel–rail contact forces at rail welds (Steenbergen 2008) as a service.
  description: |
    Upload trolley measurements of rail welds; background workers compute the dynamic contact
    force of every weld at every configured speed (plus the section's line speed) in both running
    directions; query the maintenance list worst first.

    Units are in every field name: `_mm`, `_km`, `_kmh`, `_kn`, `_mrad`, `_ms`; model parameters are SI
    (`_n`, `_m`, `_kg`, `_n_per_m`, `_n_per_m2`, `_n_m2`, `_kg_per_m`).
    Timestamps are RFC 3339, stored and returned in UTC at one-second resolution.
    Errors are `application/problem+json` (RFC 9457).

    Authentication: `Authorization: Bearer <token>`. Scopes: `ingest` (uploads; may follow jobs),
    `read` (queries, dashboards) and `admin` (sections and tokens; implies the other two).
    For read endpoints the credential may instead be the dashboard's HttpOnly, SameSite=Strict
    cookie `weldforce_token`: it carries a server-side session id made by the dashboard sign-in
    (random, stored hashed, 12 h, bound to the token it was made from; ended by sign-out and by
    revoking that token), never a token, and a session id is not accepted as a bearer token.
    With the service's `--public-read` flag, read endpoints need no token.

    Contact law (issue 11): every result says which law produced its numbers, `contact_model`
    `linear` (the paper's spring linearised at the static load, Eq. 36) or `hertz` (the nonlinear
    Hertz law P = C_H·δ^{3/2}, which lets the wheel leave the rail: the dynamic force is exactly
    −Q while contact is lost), and `contact_loss_ms`, the time without contact (with `hertz` the
    time the contact force is zero; with `linear` the time the linear force is below −Q, where that
    law is not physical). A section computes with its own `contact_model` (`linear`, `hertz` or
    `auto`), or with the service's default when it has none (null): `weldforce serve --contact
    linear|hertz|auto` (environment `WELDFORCE_CONTACT`, default `auto`). `auto` computes the
    linear result and recomputes with `hertz` where it leaves its validity (DAF > 2 or a dynamic
    force below −Q). The contact law is part of the model fingerprint: changing a section's
    `contact_model` or the service's default makes the results concerned stale and recomputes them.

    Every operation may answer 503 with `Retry-After` (problem+json) when the service is at its
    connection cap (`/healthz` and `/readyz` keep answering normally), and uploads also when the
    cap on uploads in flight is reached.
servers:
  - url: http://127.0.0.1:8080
security:
  - bearer: []
tags:
  - name: operations
  - name: sections
  - name: measurements
  - name: jobs
  - name: tokens
  - name: statistics
  - name: export
  - name: dashboard
paths:
  /healthz:
    get:
      tags: [operations]
      summary: 'Liveness: the process answers.'
      operationId: healthz
      security: []
      responses:
        '200':
          description: Alive.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Status'}
  /readyz:
    get:
      tags: [operations]
      summary: 'Readiness: the database answers and every migration is applied.'
      operationId: readyz
      security: []
      responses:
        '200':
          description: Ready.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Status'}
        '503': {$ref: '#/components/responses/Unavailable'}
  /openapi.yaml:
    get:
      tags: [operations]
      summary: This document.
      operationId: openapi
      security: []
      responses:
        '200':
          description: 'This OpenAPI 3.1 document as YAML (content type `application/yaml`).'
          content:
            application/yaml:
              # A YAML-aware validator parses the body before checking it: the schema describes
              # the parsed document (a mapping), not the text.
              schema: {$ref: '#/components/schemas/OpenApiDocument'}
        '503': {$ref: '#/components/responses/Unavailable'}
  /metrics:
    get:
      tags: [operations]
      summary: Prometheus metrics (text format 0.0.4).
      description: |
        `weldforce_http_requests_total{method,route,status}`, `weldforce_measurements_ingested_total`,
        `weldforce_measurements_computed_total`, `weldforce_computations_failed_total`,
        `weldforce_computation_seconds` (histogram, one measurement at all speeds and directions),
        `weldforce_jobs{status}` and `weldforce_tasks{status}` (gauges read from the database),
        `weldforce_stale_measurements` (gauge read from the database: measurements whose results were
        computed by an older model and are queued for recomputation; 0 when none).
      operationId: metrics
      security: []
      responses:
        '200':
          description: Metrics.
          content:
            text/plain:
              schema: {type: string}
        '503': {$ref: '#/components/responses/Unavailable'}
  /api/v1/sections:
    get:
      tags: [sections]
      summary: List sections (read).
      operationId: listSections
      parameters:
        - {$ref: '#/components/parameters/limit'}
        - {$ref: '#/components/parameters/cursor'}
      responses:
        '200':
          description: A page of sections in id order.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/SectionPage'}
        '400': {$ref: '#/components/responses/Problem'}
        '401': {$ref: '#/components/responses/Problem'}
        '403': {$ref: '#/components/responses/Problem'}
        '422': {$ref: '#/components/responses/Problem'}
        '503': {$ref: '#/components/responses/Unavailable'}
    post:
      tags: [sections]
      summary: Create a section (admin).
      operationId: createSection
      requestBody:
        required: true
        content:
          application/json:
            schema: {$ref: '#/components/schemas/SectionCreate'}
      responses:
        '201':
          description: Created.
          headers:
            Location:
              schema: {type: string}
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Section'}
        '400': {$ref: '#/components/responses/Problem'}
        '401': {$ref: '#/components/responses/Problem'}
        '403': {$ref: '#/components/responses/Problem'}
        '408': {$ref: '#/components/responses/Problem'}
        '409': {$ref: '#/components/responses/Problem'}
        '413': {$ref: '#/components/responses/Problem'}
        '415': {$ref: '#/components/responses/Problem'}
        '422': {$ref: '#/components/responses/Problem'}
        '503': {$ref: '#/components/responses/Unavailable'}
  /api/v1/sections/{section_id}:
    parameters:
      - {$ref: '#/components/parameters/section_id'}
    get:
      tags: [sections]
      summary: One section with its counts (read).
      operationId: getSection
      responses:
        '200':
          description: The section.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/SectionDetail'}
        '401': {$ref: '#/components/responses/Problem'}
        '403': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
        '503': {$ref: '#/components/responses/Unavailable'}
    patch:
      tags: [sections]
      summary: Change a section (admin). A change of parameters or line speed re-queues its welds.
      description: |
        Every field is optional. A new `rail` resets the track parameters to that preset; `track`
        overrides in the same body apply on top. `contact_model` absent leaves the contact law as it
        is, null returns the section to the service's default. When the model parameters, the contact
        law or the line speed change, one `recompute` job is queued for every stored measurement of
        the section. From a change of the model parameters or the contact law until that job has
        written a measurement's new results, its results are marked `stale: true` (Measurement,
        WeldRow, ExportRow) and counted (`stale_measurements`).
      operationId: patchSection
      requestBody:
        required: true
        content:
          application/json:
            schema: {$ref: '#/components/schemas/SectionPatch'}
      responses:
        '200':
          description: The changed section and the re-computation job, if one was queued.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/SectionPatched'}
        '400': {$ref: '#/components/responses/Problem'}
        '401': {$ref: '#/components/responses/Problem'}
        '403': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
        '408': {$ref: '#/components/responses/Problem'}
        '409': {$ref: '#/components/responses/Problem'}
        '413': {$ref: '#/components/responses/Problem'}
        '415': {$ref: '#/components/responses/Problem'}
        '422': {$ref: '#/components/responses/Problem'}
        '503': {$ref: '#/components/responses/Unavailable'}
  /api/v1/sections/{section_id}/measurements:
    parameters:
      - {$ref: '#/components/parameters/section_id'}
    post:
      tags: [measurements]
      summary: Upload a batch of measurements (ingest).
      description: |
        A batch is atomic: every measurement is stored, or none and the answer lists every bad item
        (`index` for JSON, `row` for CSV/RAILPROF) with its reason (at most 10 000 entries; `detail`
        gives the full count). `measurement_id` is the client's
        key: sending the same measurement again is a no-op success (listed in `duplicate_ids`);
        the same id with other content is 409.

        - `application/json`: `{"measurements": [...]}`.
        - `text/csv`: long format, one row per sample, header
          `measurement_id,weld_id,measured_at,position_km,rail_side,x_mm,z_mm` (columns in any order;
          `position_km` and `rail_side` may be empty; no quoted commas).
        - `text/plain`: one RAILPROF-style ASCII export (`x vert hor`), metadata in the query string.
      operationId: uploadMeasurements
      parameters:
        - {name: measurement_id, in: query, required: false, description: RAILPROF upload only., schema: {type: string}}
        - {name: weld_id, in: query, required: false, description: RAILPROF upload only., schema: {type: string}}
        - {name: measured_at, in: query, required: false, description: RAILPROF upload only (RFC 3339)., schema: {type: string}}
        - {name: position_km, in: query, required: false, description: RAILPROF upload only., schema: {type: number}}
        - {name: rail_side, in: query, required: false, description: RAILPROF upload only., schema: {type: string, enum: [left, right]}}
      requestBody:
        required: true
        content:
          application/json:
            schema: {$ref: '#/components/schemas/MeasurementBatch'}
          text/csv:
            schema: {type: string}
          text/plain:
            schema: {type: string}
      responses:
        '202':
          description: Stored and queued for computation.
          headers:
            Location:
              description: The job.
              schema: {type: string}
          content:
            application/json:
              schema: {$ref: '#/components/schemas/IngestAccepted'}
        '400': {$ref: '#/components/responses/Problem'}
        '401': {$ref: '#/components/responses/Problem'}
        '403': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
        '408': {$ref: '#/components/responses/Problem'}
        '409': {$ref: '#/components/responses/Problem'}
        '413': {$ref: '#/components/responses/Problem'}
        '415': {$ref: '#/components/responses/Problem'}
        '422': {$ref: '#/components/responses/Problem'}
        '503':
          description: |
            Nothing was stored; retry after `Retry-After` seconds. Either the cap on uploads in
            flight (`--max-uploads`) is reached (answered before the body is read), the service is
            at its connection cap (`--max-connections`), or the database stayed busy (locked by
            other writers) beyond its timeout.
          headers:
            Retry-After: {$ref: '#/components/headers/Retry-After'}
          content:
            application/problem+json:
              schema: {$ref: '#/components/schemas/Problem'}
  /api/v1/sections/{section_id}/welds:
    parameters:
      - {$ref: '#/components/parameters/section_id'}
    get:
      tags: [sections]
      summary: The maintenance list (read) — one row per weld (its latest measurement), worst first.
      operationId: listWelds
      parameters:
        - {name: speed_kmh, in: query, required: false, description: 'Speed of the listed results; default the line speed. Must be a computed speed.', schema: {type: number}}
        - {name: sort, in: query, required: false, description: 'level, max_abs_force_kn, qi, daf, weld_id, measured_at or position_km; prefix - for descending. Default -max_abs_force_kn. `level` orders by the levels'' basis quantity (QI or DAF), which orders by level and within a level by that quantity.', schema: {type: string}}
        - {name: qi_gt, in: query, required: false, schema: {type: number}}
        - {name: force_gt_kn, in: query, required: false, schema: {type: number}}
        - {name: contact_loss, in: query, required: false, schema: {type: boolean}}
        - {name: warnings, in: query, required: false, description: 'true: only welds whose latest measurement has data-quality warnings (warnings_count > 0); false: only those without. Welds not checked yet (warnings_count null) match neither. Anything but true or false is a 400.', schema: {type: boolean}}
        - {name: level, in: query, required: false, description: 'Only welds at these levels (comma-separated: ok, alert, intervention, immediate), judged at the listed speed; welds not computed match none. Another name is a 422.', schema: {type: string}}
        - {name: reaching_level, in: query, required: false, description: 'alert, intervention or immediate: only welds not yet at that level whose trend (see Trend) reaches it by as_of + within_days — earlier dates included (the trend says the weld is there already). Rows carry reaching_level_date.', schema: {type: string, enum: [alert, intervention, immediate]}}
        - {name: within_days, in: query, required: false, description: 'Horizon of reaching_level (days, 1–36525; default 365). Only with reaching_level.', schema: {type: number, minimum: 1, maximum: 36525}}
        - {name: as_of, in: query, required: false, description: 'Start of the horizon (YYYY-MM-DD; default today, UTC). Only with reaching_level.', schema: {type: string, format: date}}
        - {$ref: '#/components/parameters/limit'}
        - {$ref: '#/components/parameters/cursor'}
      responses:
        '200':
          description: A page of welds.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/WeldPage'}
        '400': {$ref: '#/components/responses/Problem'}
        '401': {$ref: '#/components/responses/Problem'}
        '403': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
        '422': {$ref: '#/components/responses/Problem'}
        '503': {$ref: '#/components/responses/Unavailable'}
  /api/v1/sections/{section_id}/welds.csv:
    parameters:
      - {$ref: '#/components/parameters/section_id'}
    get:
      tags: [sections]
      summary: Every weld the maintenance list's filters select, in its order, as CSV (read).
      description: The same query as the list without limit and cursor (422 if given). Columns section_id, weld_id, measurement_id, measured_at, position_km, rail_side, measurement_count, max_abs_inclination_25mm_mrad, speed_kmh, max_abs_force_kn, daf, qi, level, reaching_level_date, contact_loss, contact_model, contact_loss_ms, warnings_count, computed_at, stale; text fields defused against spreadsheet formulas.
      operationId: exportWeldListCsv
      parameters:
        - {name: speed_kmh, in: query, required: false, description: 'As in the list.', schema: {type: number}}
        - {name: sort, in: query, required: false, description: 'level, max_abs_force_kn, qi, daf, weld_id, measured_at or position_km; prefix - for descending. Default -max_abs_force_kn. `level` orders by the levels'' basis quantity (QI or DAF), which orders by level and within a level by that quantity.', schema: {type: string}}
        - {name: qi_gt, in: query, required: false, schema: {type: number}}
        - {name: force_gt_kn, in: query, required: false, schema: {type: number}}
        - {name: contact_loss, in: query, required: false, schema: {type: boolean}}
        - {name: warnings, in: query, required: false, description: 'true: only welds whose latest measurement has data-quality warnings (warnings_count > 0); false: only those without. Welds not checked yet (warnings_count null) match neither. Anything but true or false is a 400.', schema: {type: boolean}}
        - {name: level, in: query, required: false, description: 'Only welds at these levels (comma-separated: ok, alert, intervention, immediate), judged at the listed speed; welds not computed match none. Another name is a 422.', schema: {type: string}}
        - {name: reaching_level, in: query, required: false, description: 'alert, intervention or immediate: only welds not yet at that level whose trend (see Trend) reaches it by as_of + within_days — earlier dates included (the trend says the weld is there already). Rows carry reaching_level_date.', schema: {type: string, enum: [alert, intervention, immediate]}}
        - {name: within_days, in: query, required: false, description: 'Horizon of reaching_level (days, 1–36525; default 365). Only with reaching_level.', schema: {type: number, minimum: 1, maximum: 36525}}
        - {name: as_of, in: query, required: false, description: 'Start of the horizon (YYYY-MM-DD; default today, UTC). Only with reaching_level.', schema: {type: string, format: date}}
      responses:
        '200':
          description: The rows (streamed).
          content:
            text/csv:
              schema: {type: string}
        '400': {$ref: '#/components/responses/Problem'}
        '401': {$ref: '#/components/responses/Problem'}
        '403': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
        '422': {$ref: '#/components/responses/Problem'}
        '503': {$ref: '#/components/responses/Unavailable'}
  /api/v1/sections/{section_id}/welds.json:
    parameters:
      - {$ref: '#/components/parameters/section_id'}
    get:
      tags: [sections]
      summary: Every weld the maintenance list's filters select, in its order, as a JSON array of WeldRow (read).
      description: The same query as the list without limit and cursor (422 if given).
      operationId: exportWeldListJson
      parameters:
        - {name: speed_kmh, in: query, required: false, description: 'As in the list.', schema: {type: number}}
        - {name: sort, in: query, required: false, description: 'level, max_abs_force_kn, qi, daf, weld_id, measured_at or position_km; prefix - for descending. Default -max_abs_force_kn. `level` orders by the levels'' basis quantity (QI or DAF), which orders by level and within a level by that quantity.', schema: {type: string}}
        - {name: qi_gt, in: query, required: false, schema: {type: number}}
        - {name: force_gt_kn, in: query, required: false, schema: {type: number}}
        - {name: contact_loss, in: query, required: false, schema: {type: boolean}}
        - {name: warnings, in: query, required: false, description: 'true: only welds whose latest measurement has data-quality warnings (warnings_count > 0); false: only those without. Welds not checked yet (warnings_count null) match neither. Anything but true or false is a 400.', schema: {type: boolean}}
        - {name: level, in: query, required: false, description: 'Only welds at these levels (comma-separated: ok, alert, intervention, immediate), judged at the listed speed; welds not computed match none. Another name is a 422.', schema: {type: string}}
        - {name: reaching_level, in: query, required: false, description: 'alert, intervention or immediate: only welds not yet at that level whose trend (see Trend) reaches it by as_of + within_days — earlier dates included (the trend says the weld is there already). Rows carry reaching_level_date.', schema: {type: string, enum: [alert, intervention, immediate]}}
        - {name: within_days, in: query, required: false, description: 'Horizon of reaching_level (days, 1–36525; default 365). Only with reaching_level.', schema: {type: number, minimum: 1, maximum: 36525}}
        - {name: as_of, in: query, required: false, description: 'Start of the horizon (YYYY-MM-DD; default today, UTC). Only with reaching_level.', schema: {type: string, format: date}}
      responses:
        '200':
          description: The rows (streamed).
          content:
            application/json:
              schema:
                type: array
                items: {$ref: '#/components/schemas/WeldRow'}
        '400': {$ref: '#/components/responses/Problem'}
        '401': {$ref: '#/components/responses/Problem'}
        '403': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
        '422': {$ref: '#/components/responses/Problem'}
        '503': {$ref: '#/components/responses/Unavailable'}
  /api/v1/sections/{section_id}/welds/{weld_id}:
    parameters:
      - {$ref: '#/components/parameters/section_id'}
      - {name: weld_id, in: path, required: true, schema: {type: string}}
    get:
      tags: [sections]
      summary: One weld with all its measurements over time and its trend (read).
      operationId: getWeld
      responses:
        '200':
          description: The weld.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/WeldDetail'}
        '401': {$ref: '#/components/responses/Problem'}
        '403': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
        '503': {$ref: '#/components/responses/Unavailable'}
  /api/v1/sections/{section_id}/track-model:
    parameters:
      - {$ref: '#/components/parameters/section_id'}
    get:
      tags: [sections]
      summary: The section's track model as the paper's Section 7 studies it (read).
      description: |
        Under the section's own parameters (the ones its results are computed with), linear contact:
        P1 and P2 of a 2 mrad ramp of 25 mm and of 400 mm at 20, 40, …, 300 km/h and the line speed
        (Figs. 5–6), and the contact force per unit irregularity |F̃/z̃| over 1–3000 Hz with its local
        maxima (Fig. 3) for the section's support and every support stiffness ×1.5 and ×0.5. P1 is the
        first local maximum of the force after the ramp starts; P2 the largest local maximum between
        T₂/8 and T₂/2 (T₂ = 1/resonance_hz) while the ramp still rises, null when it does not develop.
        The same numbers as the dashboard's track-model page and `weldforce ramp` / `weldforce spectrum`.
      operationId: getTrackModel
      responses:
        '200':
          description: The track model.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/TrackModel'}
        '401': {$ref: '#/components/responses/Problem'}
        '403': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
        '503': {$ref: '#/components/responses/Unavailable'}
  /api/v1/measurements/{measurement_id}:
    parameters:
      - {$ref: '#/components/parameters/measurement_id'}
    get:
      tags: [measurements]
      summary: A measurement with its geometry metrics and results (read).
      description: While not computed yet, `status` is the state of its computation and `results` is empty.
      operationId: getMeasurement
      responses:
        '200':
          description: The measurement.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Measurement'}
        '401': {$ref: '#/components/responses/Problem'}
        '403': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
        '503': {$ref: '#/components/responses/Unavailable'}
  /api/v1/measurements/{measurement_id}/history:
    parameters:
      - {$ref: '#/components/parameters/measurement_id'}
    get:
      tags: [measurements]
      summary: Force, wheel and rail time histories of one overpass, and the geometry (read).
      operationId: getHistory
      parameters:
        - {name: speed_kmh, in: query, required: true, description: 'Any speed in 10–400 km/h, not only the computed set: the history is computed on demand.', schema: {type: number, minimum: 10, maximum: 400}}
        - {name: direction, in: query, required: false, schema: {type: string, enum: [forward, reverse], default: forward}}
        - {name: points, in: query, required: false, description: 'Samples of each history; `points × samples` of the profile is capped (422 beyond, see the answer).', schema: {type: integer, minimum: 2, maximum: 20000, default: 1000}}
      responses:
        '200':
          description: The histories.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/History'}
        '400': {$ref: '#/components/responses/Problem'}
        '401': {$ref: '#/components/responses/Problem'}
        '403': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
        '422': {$ref: '#/components/responses/HistoryTooLarge'}
        '503': {$ref: '#/components/responses/Unavailable'}
  /api/v1/jobs/{job_id}:
    parameters:
      - {name: job_id, in: path, required: true, schema: {type: string}}
    get:
      tags: [jobs]
      summary: State of a computation job (ingest or read).
      operationId: getJob
      responses:
        '200':
          description: The job.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Job'}
        '401': {$ref: '#/components/responses/Problem'}
        '403': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
        '503': {$ref: '#/components/responses/Unavailable'}
  /api/v1/tokens:
    get:
      tags: [tokens]
      summary: List tokens (admin); secrets are never shown.
      operationId: listTokens
      responses:
        '200':
          description: Every token.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/TokenList'}
        '401': {$ref: '#/components/responses/Problem'}
        '403': {$ref: '#/components/responses/Problem'}
        '503': {$ref: '#/components/responses/Unavailable'}
    post:
      tags: [tokens]
      summary: Create a token (admin); the secret is in this answer only.
      operationId: createToken
      requestBody:
        required: true
        content:
          application/json:
            schema: {$ref: '#/components/schemas/TokenCreate'}
      responses:
        '201':
          description: Created.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/TokenCreated'}
        '400': {$ref: '#/components/responses/Problem'}
        '401': {$ref: '#/components/responses/Problem'}
        '403': {$ref: '#/components/responses/Problem'}
        '408': {$ref: '#/components/responses/Problem'}
        '413': {$ref: '#/components/responses/Problem'}
        '415': {$ref: '#/components/responses/Problem'}
        '422': {$ref: '#/components/responses/Problem'}
        '503': {$ref: '#/components/responses/Unavailable'}
  /api/v1/tokens/{token_id}:
    parameters:
      - {name: token_id, in: path, required: true, schema: {type: string}}
    delete:
      tags: [tokens]
      summary: Revoke a token (admin).
      operationId: revokeToken
      responses:
        '204': {description: Revoked.}
        '401': {$ref: '#/components/responses/Problem'}
        '403': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
        '503': {$ref: '#/components/responses/Unavailable'}
  /api/v1/sections/{section_id}/statistics:
    parameters:
      - {$ref: '#/components/parameters/section_id'}
    get:
      tags: [statistics]
      summary: Statistics of a section's weld population (read).
      description: |
        Over the latest measurement of every weld (optionally of those measured within
        measured_from..measured_to): Table 2 statistics, maximum-likelihood lognormal fits with
        normal/lognormal probability tests (PPCC, Anderson–Darling, Kolmogorov–Smirnov) and plot
        points, per speed and direction (forward, reverse, both) the force-on-inclination lines
        with γ = a/V, pooled γ (Eq. 41), and mean force against speed (Fig. 18). A statistic the
        population cannot support is `{"available": false, "reason": ...}`, never NaN. Answers are
        cached until a measurement is added or results are written (header x-statistics-cache).
      operationId: sectionStatistics
      parameters:
        - {$ref: '#/components/parameters/measured_from'}
        - {$ref: '#/components/parameters/measured_to'}
      responses:
        '200':
          description: The statistics.
          headers:
            x-statistics-cache: {description: '`hit` (served from the cache) or `miss` (computed).', schema: {type: string, enum: [hit, miss]}}
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Statistics'}
        '400': {$ref: '#/components/responses/Problem'}
        '401': {$ref: '#/components/responses/Problem'}
        '403': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
        '422': {$ref: '#/components/responses/Problem'}
        '503': {$ref: '#/components/responses/Unavailable'}
  /api/v1/statistics:
    get:
      tags: [statistics]
      summary: Statistics of several sections or of the whole network (read).
      operationId: statistics
      parameters:
        - {name: section_id, in: query, required: false, description: 'Repeatable or comma-separated; omitted: the whole network.', schema: {type: array, items: {type: string}}, style: form, explode: true}
        - {$ref: '#/components/parameters/measured_from'}
        - {$ref: '#/components/parameters/measured_to'}
      responses:
        '200':
          description: The statistics.
          headers:
            x-statistics-cache: {description: '`hit` (served from the cache) or `miss` (computed).', schema: {type: string, enum: [hit, miss]}}
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Statistics'}
        '400': {$ref: '#/components/responses/Problem'}
        '401': {$ref: '#/components/responses/Problem'}
        '403': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
        '422': {$ref: '#/components/responses/Problem'}
        '503': {$ref: '#/components/responses/Unavailable'}
  /api/v1/forecast:
    get:
      tags: [statistics]
      summary: Force forecast for a weld population (Section 8 of the paper) (read).
      description: |
        From the mean and sd (or CoV) of the max abs inclination alone: θ is lognormal, and through
        F = γ·V·θ (V in m/s, θ in mrad, F in kN) so is the max abs dynamic force at each speed, with
        the same σ and μ + ln(γ·V) — the paper's Section 8 algebra: each speed's `force`,
        `probability_above_threshold`, `expected_welds_above_threshold` and `density`.
        P(F > threshold_kn) (default 112.5 kN, the static wheel load: contact loss) and, with
        `welds`, the expected count above it.

        That algebra leaves out how welds of one inclination scatter about the regression line.
        With a population of at least 30 welds with results (the network, one `section_id` or one
        `rail_profile`), each speed also has `force_with_scatter`: per population speed V the log
        residuals r_i = ln F_i(V) − ln(γ̂·V·θ_i) of its welds (forward direction, γ̂ the pooled fit)
        have mean m_V and sd s_V, and ln F ~ N(μ_θ + ln(γ·V) + m_V, σ_θ² + s_V²); at other speeds
        m_V and s_V² are linear in V between the two neighbouring population speeds, constant
        beyond (`residual_speeds_kmh`). A bootstrap over welds (whole welds with replacement,
        `bootstrap_resamples` resamples from `seed`, reproducible) refits γ*, m*_V and s*_V per
        resample and gives 95 % percentile intervals of γ (`gamma_bootstrap`, per rail profile in
        `gamma_by_rail_profile`) and of the with-scatter exceedance (per speed `bootstrap`; with
        the request's γ if given, else γ*). `methods` says which is which in one sentence each.
      operationId: forecast
      parameters:
        - {name: mean_inclination_mrad, in: query, required: true, description: Mean max abs inclination of the weld population., schema: {type: number, exclusiveMinimum: 0}}
        - {name: sd_inclination_mrad, in: query, required: false, schema: {type: number}}
        - {name: cov_inclination, in: query, required: false, description: 'Instead of sd_inclination_mrad; neither given: Table 2''s CoV 0.72.', schema: {type: number}}
        - {name: speeds_kmh, in: query, required: false, description: Comma-separated., schema: {type: string}}
        - {name: threshold_kn, in: query, required: false, schema: {type: number}}
        - {name: welds, in: query, required: false, schema: {type: integer}}
        - {name: gamma, in: query, required: false, description: 'γ in kN per (m/s · mrad); default the population''s pooled fit when ≥ 30 of its welds have results, else 0.19 (gamma_source says which).', schema: {type: number}}
        - {name: section_id, in: query, required: false, description: 'The population is this section''s welds (default the network); unknown: 404.', schema: {type: string}}
        - {name: rail_profile, in: query, required: false, description: 'The population is the network''s welds on sections of this rail, 54E1 or 60E1 (UIC54/UIC60 as the sections accept them); not with section_id.', schema: {type: string}}
        - {name: bootstrap_resamples, in: query, required: false, description: 'Bootstrap resamples over welds; 0 = no bootstrap.', schema: {type: integer, minimum: 0, maximum: 2000, default: 200}}
        - {name: seed, in: query, required: false, description: 'Bootstrap seed (unsigned 64-bit); the same seed gives the same intervals.', schema: {type: integer, minimum: 0, default: 1}}
      responses:
        '200':
          description: The forecast.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Forecast'}
        '400': {$ref: '#/components/responses/Problem'}
        '401': {$ref: '#/components/responses/Problem'}
        '403': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
        '422': {$ref: '#/components/responses/Problem'}
        '503': {$ref: '#/components/responses/Unavailable'}
  /api/v1/export/welds.csv:
    get:
      tags: [export]
      summary: Export, one row per weld and speed, as CSV (read).
      operationId: exportWeldsCsv
      parameters:
        - {name: section_id, in: query, required: false, description: 'Repeatable or comma-separated; default every section.', schema: {type: array, items: {type: string}}, style: form, explode: true}
        - {name: measurements, in: query, required: false, schema: {type: string, enum: [latest, all], default: latest}}
        - {name: speed_kmh, in: query, required: false, description: Only this speed., schema: {type: number}}
      responses:
        '200':
          description: The rows (streamed).
          content:
            text/csv:
              schema: {type: string}
        '400': {$ref: '#/components/responses/Problem'}
        '401': {$ref: '#/components/responses/Problem'}
        '403': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
        '422': {$ref: '#/components/responses/Problem'}
        '503': {$ref: '#/components/responses/Unavailable'}
  /api/v1/export/welds.json:
    get:
      tags: [export]
      summary: Export, one row per weld and speed, as JSON (read).
      operationId: exportWeldsJson
      parameters:
        - {name: section_id, in: query, required: false, description: 'Repeatable or comma-separated; default every section.', schema: {type: array, items: {type: string}}, style: form, explode: true}
        - {name: measurements, in: query, required: false, schema: {type: string, enum: [latest, all], default: latest}}
        - {name: speed_kmh, in: query, required: false, description: Only this speed., schema: {type: number}}
      responses:
        '200':
          description: The rows (streamed), an array of `ExportRow`.
          content:
            application/json:
              schema:
                type: array
                items: {$ref: '#/components/schemas/ExportRow'}
        '400': {$ref: '#/components/responses/Problem'}
        '401': {$ref: '#/components/responses/Problem'}
        '403': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
        '422': {$ref: '#/components/responses/Problem'}
        '503': {$ref: '#/components/responses/Unavailable'}
  /:
    get:
      tags: [dashboard]
      summary: Redirect to the dashboard.
      operationId: root
      security: []
      responses:
        '303': {description: See /dashboard.}
        '503': {$ref: '#/components/responses/Unavailable'}
  /dashboard:
    get:
      tags: [dashboard]
      summary: Network overview page (read; cookie or public read).
      operationId: dashboardOverview
      security: [{cookie: []}, {bearer: []}, {}]
      responses:
        '200': {$ref: '#/components/responses/Html'}
        '303': {description: Not signed in; redirect to the sign-in form.}
        '400': {$ref: '#/components/responses/Html'}
        '401': {$ref: '#/components/responses/Html'}
        '403': {$ref: '#/components/responses/Html'}
        '404': {$ref: '#/components/responses/Html'}
        '503': {$ref: '#/components/responses/UnavailablePage'}
  /dashboard/sections/{section_id}:
    parameters:
      - {$ref: '#/components/parameters/section_id'}
    get:
      tags: [dashboard]
      summary: Section page with its maintenance list and charts (read).
      operationId: dashboardSection
      security: [{cookie: []}, {bearer: []}, {}]
      parameters:
        - {name: direction, in: query, required: false, description: Running direction of the charts and statistics., schema: {type: string, enum: [forward, reverse, both], default: forward}}
        - {name: page, in: query, required: false, description: 'Page of the maintenance list (50 rows), from 0.', schema: {type: integer, minimum: 0}}
      responses:
        '200': {$ref: '#/components/responses/Html'}
        '303': {description: Not signed in; redirect to the sign-in form.}
        '400': {$ref: '#/components/responses/Html'}
        '401': {$ref: '#/components/responses/Html'}
        '403': {$ref: '#/components/responses/Html'}
        '404': {$ref: '#/components/responses/Html'}
        '503': {$ref: '#/components/responses/UnavailablePage'}
  /dashboard/sections/{section_id}/track-model:
    parameters:
      - {$ref: '#/components/parameters/section_id'}
    get:
      tags: [dashboard]
      summary: The section's track model (Figs. 3, 5, 6 under its parameters), the page of GET /api/v1/sections/{section_id}/track-model (read).
      operationId: dashboardTrackModel
      security: [{cookie: []}, {bearer: []}, {}]
      responses:
        '200': {$ref: '#/components/responses/Html'}
        '303': {description: Not signed in; redirect to the sign-in form.}
        '401': {$ref: '#/components/responses/Html'}
        '403': {$ref: '#/components/responses/Html'}
        '404': {$ref: '#/components/responses/Html'}
        '503': {$ref: '#/components/responses/UnavailablePage'}
  /dashboard/sections/{section_id}/welds/{weld_id}:
    parameters:
      - {$ref: '#/components/parameters/section_id'}
      - {name: weld_id, in: path, required: true, schema: {type: string}}
    get:
      tags: [dashboard]
      summary: Weld page with its measurement history and force charts (read).
      operationId: dashboardWeld
      security: [{cookie: []}, {bearer: []}, {}]
      parameters:
        - {name: measurement_id, in: query, required: false, description: Which measurement of the weld; default the latest., schema: {type: string}}
        - {name: speed_kmh, in: query, required: false, description: Speed of the force history; default the line speed., schema: {type: number, minimum: 10, maximum: 400}}
        - {name: direction, in: query, required: false, schema: {type: string, enum: [forward, reverse], default: forward}}
      responses:
        '200': {$ref: '#/components/responses/Html'}
        '303': {description: Not signed in; redirect to the sign-in form.}
        '400': {$ref: '#/components/responses/Html'}
        '401': {$ref: '#/components/responses/Html'}
        '403': {$ref: '#/components/responses/Html'}
        '404': {$ref: '#/components/responses/Html'}
        '503': {$ref: '#/components/responses/UnavailablePage'}
  /dashboard/sign-in:
    get:
      tags: [dashboard]
      summary: Sign-in form (paste a read token).
      operationId: dashboardSignInForm
      security: []
      parameters:
        - {name: next, in: query, required: false, description: Dashboard path to return to after signing in., schema: {type: string}}
      responses:
        '200': {$ref: '#/components/responses/Html'}
        '503': {$ref: '#/components/responses/Unavailable'}
    post:
      tags: [dashboard]
      summary: Sign in with a read token; starts a 12 h session and sets its id (not the token) in the HttpOnly SameSite cookie weldforce_token.
      operationId: dashboardSignIn
      security: []
      requestBody:
        required: true
        content:
          application/x-www-form-urlencoded:
            schema:
              type: object
              properties:
                token: {type: string}
                next: {type: string}
      responses:
        '303': {description: Signed in; redirect to `next`.}
        '400': {$ref: '#/components/responses/Html'}
        '401': {$ref: '#/components/responses/Html'}
        '403': {$ref: '#/components/responses/Html'}
        '415': {$ref: '#/components/responses/Html'}
        '422': {$ref: '#/components/responses/Html'}
        '503': {$ref: '#/components/responses/Unavailable'}
  /dashboard/sign-in/{code}:
    parameters:
      - {name: code, in: path, required: true, schema: {type: string}}
    get:
      tags: [dashboard]
      summary: One-time sign-in link (printed by `weldforce demo`, valid 24 h, used once); starts a session like the form. The code is redacted in the request log.
      operationId: dashboardSignInLink
      security: []
      responses:
        '303': {description: Signed in; redirect to the dashboard.}
        '401': {$ref: '#/components/responses/Html'}
        '404': {$ref: '#/components/responses/Html'}
        '503': {$ref: '#/components/responses/Unavailable'}
  /dashboard/sign-out:
    post:
      tags: [dashboard]
      summary: Sign out (ends the session on the server and clears the cookie).
      operationId: dashboardSignOut
      security: []
      responses:
        '303': {description: Signed out; redirect to the sign-in form.}
        '403': {$ref: '#/components/responses/Html'}
        '503': {$ref: '#/components/responses/Unavailable'}
  /dashboard/assets/style.css:
    get:
      tags: [dashboard]
      summary: Dashboard stylesheet.
      operationId: dashboardCss
      security: []
      responses:
        '200':
          description: CSS.
          content:
            text/css:
              schema: {type: string}
        '503': {$ref: '#/components/responses/Unavailable'}
  /dashboard/assets/app.js:
    get:
      tags: [dashboard]
      summary: Dashboard script (progressive enhancement only).
      operationId: dashboardJs
      security: []
      responses:
        '200':
          description: JavaScript.
          content:
            text/javascript:
              schema: {type: string}
        '503': {$ref: '#/components/responses/Unavailable'}
components:
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
      description: 'Token `wf_<token_id>_<secret>` from `weldforce token create` or POST /api/v1/tokens.'
    cookie:
      type: apiKey
      in: cookie
      name: weldforce_token
      description: A dashboard session id (made by the sign-in, never a token) in an HttpOnly SameSite cookie; accepted on read endpoints only.
  parameters:
    section_id:
      name: section_id
      in: path
      required: true
      schema: {$ref: '#/components/schemas/Id'}
    measurement_id:
      name: measurement_id
      in: path
      required: true
      schema: {$ref: '#/components/schemas/Id'}
    limit:
      name: limit
      in: query
      required: false
      schema: {type: integer, minimum: 1, maximum: 1000, default: 100}
    measured_from:
      name: measured_from
      in: query
      required: false
      description: RFC 3339 or a date (YYYY-MM-DD); only measurements at or after it.
      schema: {type: string}
    measured_to:
      name: measured_to
      in: query
      required: false
      description: RFC 3339 or a date (YYYY-MM-DD); only measurements at or before it.
      schema: {type: string}
    cursor:
      name: cursor
      in: query
      required: false
      description: Opaque; the `next_cursor` of the previous page.
      schema: {type: string}
  headers:
    Retry-After:
      description: Seconds to wait before retrying.
      schema: {type: integer, minimum: 0}
  responses:
    Html:
      description: An HTML page (errors are HTML pages with the matching status).
      content:
        text/html:
          schema: {type: string}
    Problem:
      description: An RFC 9457 problem.
      content:
        application/problem+json:
          schema: {$ref: '#/components/schemas/Problem'}
    Unavailable:
      description: |
        The service cannot take this request now: it is at its connection cap (a connection beyond
        `--max-connections` is answered once and closed; `/healthz` and `/readyz` still answer), or
        the database is unavailable or busy. Nothing was changed; retry after `Retry-After` seconds.
      headers:
        Retry-After: {$ref: '#/components/headers/Retry-After'}
      content:
        application/problem+json:
          schema: {$ref: '#/components/schemas/Problem'}
    UnavailablePage:
      description: |
        A dashboard page that cannot be built now (an HTML page), or the connection cap is reached
        (problem+json, with `Retry-After`).
      headers:
        Retry-After: {$ref: '#/components/headers/Retry-After'}
      content:
        text/html:
          schema: {type: string}
        application/problem+json:
          schema: {$ref: '#/components/schemas/Problem'}
    HistoryTooLarge:
      description: |
        An invalid parameter, or a history too costly to compute: `points × samples` of the
        measurement's profile is over the cap (2 000 000; `detail` names the most points this
        measurement allows). The problem's `errors` name the field (`points`).
      content:
        application/problem+json:
          schema: {$ref: '#/components/schemas/Problem'}
  schemas:
    OpenApiDocument:
      description: An OpenAPI 3.1 document (the parsed YAML of `GET /openapi.yaml`).
      type: object
      required: [openapi, info, paths]
      properties:
        openapi: {type: string, pattern: '^3\.1\.'}
        info: {type: object}
        paths: {type: object}
        components: {type: object}
    ExportRow:
      type: object
      additionalProperties: false
      description: |
        One weld measurement at one speed (`/api/v1/export/welds.*`); forces combine both running
        directions unless prefixed `forward_`/`reverse_`. A measurement not computed yet has one row
        with null speed, force, QI and flag fields.
      required: [section_id, rail, line_speed_kmh, weld_id, measurement_id, measured_at, measurement_count,
        position_km, rail_side, max_abs_inclination_mrad, max_abs_inclination_25mm_mrad, computed_at, speed_kmh,
        is_line_speed, qi, max_abs_force_kn, max_force_kn, min_force_kn, daf, contact_loss, outside_linear_range,
        forward_max_abs_force_kn, forward_position_of_max_mm, reverse_max_abs_force_kn, reverse_position_of_max_mm,
        contact_model, contact_loss_ms, stale]
      properties:
        section_id: {type: string}
        rail: {type: string}
        line_speed_kmh: {type: number}
        weld_id: {type: string}
        measurement_id: {type: string}
        measured_at: {$ref: '#/components/schemas/Timestamp'}
        measurement_count: {type: integer, minimum: 1}
        position_km: {type: [number, 'null']}
        rail_side: {type: [string, 'null'], enum: [left, right, null]}
        max_abs_inclination_mrad: {type: number}
        max_abs_inclination_25mm_mrad: {type: number}
        computed_at: {type: [string, 'null']}
        speed_kmh: {type: [number, 'null']}
        is_line_speed: {type: [boolean, 'null']}
        qi: {type: [number, 'null']}
        max_abs_force_kn: {type: [number, 'null']}
        max_force_kn: {type: [number, 'null']}
        min_force_kn: {type: [number, 'null']}
        daf: {type: [number, 'null']}
        contact_loss: {type: [boolean, 'null']}
        outside_linear_range: {type: [boolean, 'null']}
        forward_max_abs_force_kn: {type: [number, 'null']}
        forward_position_of_max_mm: {type: [number, 'null']}
        reverse_max_abs_force_kn: {type: [number, 'null']}
        reverse_position_of_max_mm: {type: [number, 'null']}
        contact_model: {type: [string, 'null'], enum: [linear, hertz, null], description: 'The contact law that produced max_abs_force_kn (the direction with the larger force; ties go to hertz). Null while not computed.'}
        contact_loss_ms: {type: [number, 'null'], minimum: 0, description: 'The longer time without contact of the two directions (ms); see SpeedResult.contact_loss_ms. Null while not computed.'}
        stale: {type: boolean, description: 'The results were computed by an older model than the section''s current one and are being recomputed (false while not computed). The last CSV column.'}
    Id:
      type: string
      pattern: '^[A-Za-z0-9][A-Za-z0-9._:-]{0,127}$'
    Timestamp:
      type: string
      description: RFC 3339, UTC, whole seconds.
    StatUnavailable:
      description: A statistic the population cannot support, and why.
      type: object
      additionalProperties: false
      required: [available, reason]
      properties:
        available: {type: boolean, enum: [false]}
        reason: {type: string}
    StatTestResult:
      type: object
      additionalProperties: false
      required: [statistic, p_value, statistic_is_lower_bound]
      properties:
        available: {type: boolean, enum: [true]}
        statistic: {type: number}
        p_value: {type: number, minimum: 0, maximum: 1}
        statistic_is_lower_bound: {type: boolean}
    StatSummaryMrad:
      description: Table 2 statistics (mrad); percentiles by linear interpolation (type 7); sd with divisor n − 1.
      type: object
      additionalProperties: false
      required: [n, mean_mrad, sd_mrad, cov, min_mrad, max_mrad, p50_mrad, p90_mrad, p95_mrad, p99_mrad, notes]
      properties:
        available: {type: boolean, enum: [true]}
        n: {type: integer, minimum: 1}
        mean_mrad: {type: number}
        sd_mrad: {type: [number, 'null']}
        cov: {type: [number, 'null']}
        min_mrad: {type: number}
        max_mrad: {type: number}
        p50_mrad: {type: number}
        p90_mrad: {type: number}
        p95_mrad: {type: number}
        p99_mrad: {type: number}
        notes: {type: array, items: {type: string}}
    StatLognormalMrad:
      description: Maximum-likelihood lognormal, ln(x / 1 mrad) ~ N(mu, sigma²).
      type: object
      additionalProperties: false
      required: [n, mu_ln_mrad, sigma_ln, mean_mrad, sd_mrad, cov, median_mrad]
      properties:
        available: {type: boolean, enum: [true]}
        n: {type: integer, minimum: 2}
        mu_ln_mrad: {type: number}
        sigma_ln: {type: number, exclusiveMinimum: 0}
        mean_mrad: {type: [number, 'null']}
        sd_mrad: {type: [number, 'null']}
        cov: {type: [number, 'null']}
        median_mrad: {type: [number, 'null']}
    StatHypothesisMrad:
      description: Tests of one hypothesis against its maximum-likelihood fit (normal on x, or on ln x for the lognormal).
      type: object
      additionalProperties: false
      required: [tested_on, ppcc, tested_n, anderson_darling, kolmogorov_smirnov]
      properties:
        available: {type: boolean, enum: [true]}
        tested_on: {type: string, enum: [x, ln_x]}
        mean_mrad: {type: number}
        sd_mrad: {type: number}
        mu_ln_mrad: {type: number}
        sigma_ln: {type: number}
        ppcc: {type: [number, 'null'], minimum: -1, maximum: 1}
        tested_n: {type: integer, minimum: 3}
        anderson_darling: {oneOf: [{$ref: '#/components/schemas/StatUnavailable'}, {$ref: '#/components/schemas/StatTestResult'}]}
        kolmogorov_smirnov: {oneOf: [{$ref: '#/components/schemas/StatUnavailable'}, {$ref: '#/components/schemas/StatTestResult'}]}
    StatGoodnessOfFitMrad:
      type: object
      additionalProperties: false
      required: [plotting_position, normal, lognormal]
      properties:
        plotting_position: {type: string}
        normal: {oneOf: [{$ref: '#/components/schemas/StatUnavailable'}, {$ref: '#/components/schemas/StatHypothesisMrad'}]}
        lognormal: {oneOf: [{$ref: '#/components/schemas/StatUnavailable'}, {$ref: '#/components/schemas/StatHypothesisMrad'}]}
    StatProbabilityPlotMrad:
      description: Probability-plot points (at most 200, rank-even), z = standard normal variable.
      type: object
      additionalProperties: false
      required: [n, plotting_position, rank, z, value_mrad, ln_value_mrad]
      properties:
        available: {type: boolean, enum: [true]}
        n: {type: integer, minimum: 2}
        plotting_position: {type: string}
        rank: {type: array, items: {type: integer, minimum: 1}}
        z: {type: array, items: {type: number}}
        value_mrad: {type: array, items: {type: number}}
        ln_value_mrad: {type: array, items: {type: [number, 'null']}}
    StatDensityMrad:
      description: The fitted lognormal pdf (per mrad) from 0 to its 99.5 % quantile.
      type: object
      additionalProperties: false
      required: [distribution, x_mrad, pdf_per_mrad]
      properties:
        available: {type: boolean, enum: [true]}
        distribution: {type: string, enum: [lognormal]}
        x_mrad: {type: array, items: {type: number}}
        pdf_per_mrad: {type: array, items: {type: number, minimum: 0}}
    StatQuantityMrad:
      type: object
      additionalProperties: false
      required: [summary, lognormal, goodness_of_fit, probability_plot, density]
      properties:
        summary: {oneOf: [{$ref: '#/components/schemas/StatUnavailable'}, {$ref: '#/components/schemas/StatSummaryMrad'}]}
        lognormal: {oneOf: [{$ref: '#/components/schemas/StatUnavailable'}, {$ref: '#/components/schemas/StatLognormalMrad'}]}
        goodness_of_fit: {$ref: '#/components/schemas/StatGoodnessOfFitMrad'}
        probability_plot: {oneOf: [{$ref: '#/components/schemas/StatUnavailable'}, {$ref: '#/components/schemas/StatProbabilityPlotMrad'}]}
        density: {oneOf: [{$ref: '#/components/schemas/StatUnavailable'}, {$ref: '#/components/schemas/StatDensityMrad'}]}
    ForecastDistributionMrad:
      description: A lognormal with its percentiles (mrad).
      type: object
      additionalProperties: false
      required: [mu_ln_mrad, sigma_ln, mean_mrad, sd_mrad, cov, median_mrad, p90_mrad, p95_mrad, p99_mrad, p999_mrad]
      properties:
        mu_ln_mrad: {type: number}
        sigma_ln: {type: number, exclusiveMinimum: 0}
        mean_mrad: {type: [number, 'null']}
        sd_mrad: {type: [number, 'null']}
        cov: {type: [number, 'null']}
        median_mrad: {type: [number, 'null']}
        p90_mrad: {type: [number, 'null']}
        p95_mrad: {type: [number, 'null']}
        p99_mrad: {type: [number, 'null']}
        p999_mrad: {type: [number, 'null']}
    StatSummaryKn:
      description: Table 2 statistics (kn); percentiles by linear interpolation (type 7); sd with divisor n − 1.
      type: object
      additionalProperties: false
      required: [n, mean_kn, sd_kn, cov, min_kn, max_kn, p50_kn, p90_kn, p95_kn, p99_kn, notes]
      properties:
        available: {type: boolean, enum: [true]}
        n: {type: integer, minimum: 1}
        mean_kn: {type: number}
        sd_kn: {type: [number, 'null']}
        cov: {type: [number, 'null']}
        min_kn: {type: number}
        max_kn: {type: number}
        p50_kn: {type: number}
        p90_kn: {type: number}
        p95_kn: {type: number}
        p99_kn: {type: number}
        notes: {type: array, items: {type: string}}
    StatLognormalKn:
      description: Maximum-likelihood lognormal, ln(x / 1 kn) ~ N(mu, sigma²).
      type: object
      additionalProperties: false
      required: [n, mu_ln_kn, sigma_ln, mean_kn, sd_kn, cov, median_kn]
      properties:
        available: {type: boolean, enum: [true]}
        n: {type: integer, minimum: 2}
        mu_ln_kn: {type: number}
        sigma_ln: {type: number, exclusiveMinimum: 0}
        mean_kn: {type: [number, 'null']}
        sd_kn: {type: [number, 'null']}
        cov: {type: [number, 'null']}
        median_kn: {type: [number, 'null']}
    StatHypothesisKn:
      description: Tests of one hypothesis against its maximum-likelihood fit (normal on x, or on ln x for the lognormal).
      type: object
      additionalProperties: false
      required: [tested_on, ppcc, tested_n, anderson_darling, kolmogorov_smirnov]
      properties:
        available: {type: boolean, enum: [true]}
        tested_on: {type: string, enum: [x, ln_x]}
        mean_kn: {type: number}
        sd_kn: {type: number}
        mu_ln_kn: {type: number}
        sigma_ln: {type: number}
        ppcc: {type: [number, 'null'], minimum: -1, maximum: 1}
        tested_n: {type: integer, minimum: 3}
        anderson_darling: {oneOf: [{$ref: '#/components/schemas/StatUnavailable'}, {$ref: '#/components/schemas/StatTestResult'}]}
        kolmogorov_smirnov: {oneOf: [{$ref: '#/components/schemas/StatUnavailable'}, {$ref: '#/components/schemas/StatTestResult'}]}
    StatGoodnessOfFitKn:
      type: object
      additionalProperties: false
      required: [plotting_position, normal, lognormal]
      properties:
        plotting_position: {type: string}
        normal: {oneOf: [{$ref: '#/components/schemas/StatUnavailable'}, {$ref: '#/components/schemas/StatHypothesisKn'}]}
        lognormal: {oneOf: [{$ref: '#/components/schemas/StatUnavailable'}, {$ref: '#/components/schemas/StatHypothesisKn'}]}
    StatProbabilityPlotKn:
      description: Probability-plot points (at most 200, rank-even), z = standard normal variable.
      type: object
      additionalProperties: false
      required: [n, plotting_position, rank, z, value_kn, ln_value_kn]
      properties:
        available: {type: boolean, enum: [true]}
        n: {type: integer, minimum: 2}
        plotting_position: {type: string}
        rank: {type: array, items: {type: integer, minimum: 1}}
        z: {type: array, items: {type: number}}
        value_kn: {type: array, items: {type: number}}
        ln_value_kn: {type: array, items: {type: [number, 'null']}}
    StatDensityKn:
      description: The fitted lognormal pdf (per kn) from 0 to its 99.5 % quantile.
      type: object
      additionalProperties: false
      required: [distribution, x_kn, pdf_per_kn]
      properties:
        available: {type: boolean, enum: [true]}
        distribution: {type: string, enum: [lognormal]}
        x_kn: {type: array, items: {type: number}}
        pdf_per_kn: {type: array, items: {type: number, minimum: 0}}
    StatQuantityKn:
      type: object
      additionalProperties: false
      required: [summary, lognormal, goodness_of_fit, probability_plot, density]
      properties:
        summary: {oneOf: [{$ref: '#/components/schemas/StatUnavailable'}, {$ref: '#/components/schemas/StatSummaryKn'}]}
        lognormal: {oneOf: [{$ref: '#/components/schemas/StatUnavailable'}, {$ref: '#/components/schemas/StatLognormalKn'}]}
        goodness_of_fit: {$ref: '#/components/schemas/StatGoodnessOfFitKn'}
        probability_plot: {oneOf: [{$ref: '#/components/schemas/StatUnavailable'}, {$ref: '#/components/schemas/StatProbabilityPlotKn'}]}
        density: {oneOf: [{$ref: '#/components/schemas/StatUnavailable'}, {$ref: '#/components/schemas/StatDensityKn'}]}
    ForecastDistributionKn:
      description: A lognormal with its percentiles (kn).
      type: object
      additionalProperties: false
      required: [mu_ln_kn, sigma_ln, mean_kn, sd_kn, cov, median_kn, p90_kn, p95_kn, p99_kn, p999_kn]
      properties:
        mu_ln_kn: {type: number}
        sigma_ln: {type: number, exclusiveMinimum: 0}
        mean_kn: {type: [number, 'null']}
        sd_kn: {type: [number, 'null']}
        cov: {type: [number, 'null']}
        median_kn: {type: [number, 'null']}
        p90_kn: {type: [number, 'null']}
        p95_kn: {type: [number, 'null']}
        p99_kn: {type: [number, 'null']}
        p999_kn: {type: [number, 'null']}
    StatForceOriginLine:
      description: Least squares through the origin; r_squared = 1 − SSE/Σ(y − ȳ)², r_squared_uncentered = 1 − SSE/Σy².
      type: object
      additionalProperties: false
      required: [n, slope_kn_per_mrad, slope_ci95_low_kn_per_mrad, slope_ci95_high_kn_per_mrad, r_squared, r_squared_uncentered]
      properties:
        available: {type: boolean, enum: [true]}
        n: {type: integer, minimum: 2}
        slope_kn_per_mrad: {type: number}
        slope_ci95_low_kn_per_mrad: {type: [number, 'null']}
        slope_ci95_high_kn_per_mrad: {type: [number, 'null']}
        r_squared: {type: [number, 'null']}
        r_squared_uncentered: {type: [number, 'null']}
    StatForceOlsLine:
      description: Ordinary least squares.
      type: object
      additionalProperties: false
      required: [n, slope_kn_per_mrad, intercept_kn, slope_ci95_low_kn_per_mrad, slope_ci95_high_kn_per_mrad, r_squared]
      properties:
        available: {type: boolean, enum: [true]}
        n: {type: integer, minimum: 2}
        slope_kn_per_mrad: {type: number}
        intercept_kn: {type: number}
        slope_ci95_low_kn_per_mrad: {type: [number, 'null']}
        slope_ci95_high_kn_per_mrad: {type: [number, 'null']}
        r_squared: {type: [number, 'null'], minimum: 0, maximum: 1}
    StatMeanForceOriginLine:
      description: Least squares through the origin; r_squared = 1 − SSE/Σ(y − ȳ)², r_squared_uncentered = 1 − SSE/Σy².
      type: object
      additionalProperties: false
      required: [n, slope_kn_per_mps, slope_ci95_low_kn_per_mps, slope_ci95_high_kn_per_mps, r_squared, r_squared_uncentered]
      properties:
        available: {type: boolean, enum: [true]}
        n: {type: integer, minimum: 2}
        slope_kn_per_mps: {type: number}
        slope_ci95_low_kn_per_mps: {type: [number, 'null']}
        slope_ci95_high_kn_per_mps: {type: [number, 'null']}
        r_squared: {type: [number, 'null']}
        r_squared_uncentered: {type: [number, 'null']}
    StatMeanForceOlsLine:
      description: Ordinary least squares.
      type: object
      additionalProperties: false
      required: [n, slope_kn_per_mps, intercept_kn, slope_ci95_low_kn_per_mps, slope_ci95_high_kn_per_mps, r_squared]
      properties:
        available: {type: boolean, enum: [true]}
        n: {type: integer, minimum: 2}
        slope_kn_per_mps: {type: number}
        intercept_kn: {type: number}
        slope_ci95_low_kn_per_mps: {type: [number, 'null']}
        slope_ci95_high_kn_per_mps: {type: [number, 'null']}
        r_squared: {type: [number, 'null'], minimum: 0, maximum: 1}
    StatGamma:
      description: 'γ of Eq. 41 (F = γ·θ·V), kN per (m/s · mrad), with its 95 % confidence interval (Student t).'
      type: object
      additionalProperties: false
      required: [method, n, gamma_kn_per_mps_mrad, ci95_low_kn_per_mps_mrad, ci95_high_kn_per_mps_mrad]
      properties:
        available: {type: boolean, enum: [true]}
        method: {type: string}
        n: {type: integer, minimum: 2}
        gamma_kn_per_mps_mrad: {type: number}
        ci95_low_kn_per_mps_mrad: {type: [number, 'null']}
        ci95_high_kn_per_mps_mrad: {type: [number, 'null']}
    StatDirection:
      type: object
      additionalProperties: false
      required: [n, force, through_origin, ols, gamma]
      properties:
        n: {type: integer, minimum: 0}
        force: {$ref: '#/components/schemas/StatQuantityKn'}
        through_origin: {oneOf: [{$ref: '#/components/schemas/StatUnavailable'}, {$ref: '#/components/schemas/StatForceOriginLine'}]}
        ols: {oneOf: [{$ref: '#/components/schemas/StatUnavailable'}, {$ref: '#/components/schemas/StatForceOlsLine'}]}
        gamma: {oneOf: [{$ref: '#/components/schemas/StatUnavailable'}, {$ref: '#/components/schemas/StatGamma'}]}
    StatSpeed:
      description: 'Per speed: trains passing forward, in reverse, and the larger of both per weld (Fig. 14).'
      type: object
      additionalProperties: false
      required: [speed_kmh, speed_mps, both_over_forward_mean_ratio, forward, reverse, both]
      properties:
        speed_kmh: {type: number}
        speed_mps: {type: number}
        both_over_forward_mean_ratio: {type: [number, 'null']}
        forward: {$ref: '#/components/schemas/StatDirection'}
        reverse: {$ref: '#/components/schemas/StatDirection'}
        both: {$ref: '#/components/schemas/StatDirection'}
    StatPooledGamma:
      type: object
      additionalProperties: false
      required: [speeds, all_points, from_speed_slopes]
      properties:
        speeds: {type: integer, minimum: 0}
        all_points: {oneOf: [{$ref: '#/components/schemas/StatUnavailable'}, {$ref: '#/components/schemas/StatGamma'}]}
        from_speed_slopes: {oneOf: [{$ref: '#/components/schemas/StatUnavailable'}, {$ref: '#/components/schemas/StatGamma'}]}
    StatMeanForcePoint:
      type: object
      additionalProperties: false
      required: [speed_kmh, speed_mps, n, mean_kn, sd_kn]
      properties:
        speed_kmh: {type: number}
        speed_mps: {type: number}
        n: {type: integer, minimum: 1}
        mean_kn: {type: number}
        sd_kn: {type: [number, 'null']}
    StatMeanForceVsSpeed:
      description: Mean max abs force against speed (Fig. 18).
      type: object
      additionalProperties: false
      required: [points, ols, through_origin]
      properties:
        points: {type: array, items: {$ref: '#/components/schemas/StatMeanForcePoint'}}
        ols: {oneOf: [{$ref: '#/components/schemas/StatUnavailable'}, {$ref: '#/components/schemas/StatMeanForceOlsLine'}]}
        through_origin: {oneOf: [{$ref: '#/components/schemas/StatUnavailable'}, {$ref: '#/components/schemas/StatMeanForceOriginLine'}]}
    StatPooledGammaByDirection:
      type: object
      additionalProperties: false
      required: [forward, reverse, both]
      properties:
        forward: {$ref: '#/components/schemas/StatPooledGamma'}
        reverse: {$ref: '#/components/schemas/StatPooledGamma'}
        both: {$ref: '#/components/schemas/StatPooledGamma'}
    StatMeanForceVsSpeedByDirection:
      type: object
      additionalProperties: false
      required: [forward, reverse, both]
      properties:
        forward: {$ref: '#/components/schemas/StatMeanForceVsSpeed'}
        reverse: {$ref: '#/components/schemas/StatMeanForceVsSpeed'}
        both: {$ref: '#/components/schemas/StatMeanForceVsSpeed'}
    Statistics:
      description: Statistics of a weld population (latest measurement per weld).
      type: object
      additionalProperties: false
      required: [scope, pending_measurements, stale_measurements, nonlinear_welds, nonlinear_welds_any_speed, welds, welds_with_results, inclination, speeds, pooled_gamma, mean_force_vs_speed]
      properties:
        scope: {type: object, additionalProperties: false, required: [section_ids, measured_from, measured_to], properties: {section_ids: {type: [array, 'null'], items: {type: string}}, measured_from: {type: [string, 'null']}, measured_to: {type: [string, 'null']}}}
        pending_measurements: {type: integer, minimum: 0}
        stale_measurements: {type: integer, minimum: 0, description: 'Latest measurements of the population whose results were computed by an older model than their section''s current one and are being recomputed. They are included in every figure (their forces are the best known until then) and counted here, so that two models are never mixed silently.'}
        nonlinear_welds: {type: integer, minimum: 0, description: 'Welds of the population whose latest measurement has a result at its line speed (either direction) made with the nonlinear Hertz contact (contact_model hertz): under auto, where the linear model left its validity; every computed weld of a section set to hertz. Their forces in every figure are the Hertz ones.'}
        nonlinear_welds_any_speed: {type: integer, minimum: 0, description: 'Welds whose latest measurement has a result at any speed made with the nonlinear Hertz contact.'}
        welds: {type: integer, minimum: 0}
        welds_with_results: {type: integer, minimum: 0}
        inclination: {$ref: '#/components/schemas/StatQuantityMrad'}
        speeds: {type: array, items: {$ref: '#/components/schemas/StatSpeed'}}
        pooled_gamma: {$ref: '#/components/schemas/StatPooledGammaByDirection'}
        mean_force_vs_speed: {$ref: '#/components/schemas/StatMeanForceVsSpeedByDirection'}
    ForecastSpeed:
      type: object
      additionalProperties: false
      required: [speed_kmh, speed_mps, force, probability_above_threshold, expected_welds_above_threshold, density, force_with_scatter, bootstrap]
      properties:
        speed_kmh: {type: number}
        speed_mps: {type: number}
        force: {$ref: '#/components/schemas/ForecastDistributionKn'}
        probability_above_threshold: {type: number, minimum: 0, maximum: 1}
        expected_welds_above_threshold: {type: [number, 'null'], minimum: 0}
        density: {oneOf: [{type: 'null'}, {$ref: '#/components/schemas/StatDensityKn'}]}
        force_with_scatter:
          description: 'null: the population has fewer than 30 welds with results (or no speed with 30 residuals).'
          oneOf: [{type: 'null'}, {$ref: '#/components/schemas/ForecastWithScatter'}]
        bootstrap:
          description: 'null: bootstrap_resamples = 0 or no with-scatter forecast.'
          oneOf: [{type: 'null'}, {$ref: '#/components/schemas/ForecastSpeedBootstrap'}]
    ForecastWithScatter:
      description: The force distribution with the welds' scatter about the regression, ln F ~ N(μ_θ + ln(γ·V) + m_V, σ_θ² + s_V²).
      type: object
      additionalProperties: false
      required: [mu_ln_kn, sigma_ln, mean_kn, sd_kn, cov, median_kn, p90_kn, p95_kn, p99_kn, p999_kn,
                 probability_above_threshold, expected_welds_above_threshold, log_residual_mean, log_residual_sd,
                 residual_welds, residual_speeds_kmh]
      properties:
        mu_ln_kn: {type: number}
        sigma_ln: {type: number, exclusiveMinimum: 0}
        mean_kn: {type: [number, 'null']}
        sd_kn: {type: [number, 'null']}
        cov: {type: [number, 'null']}
        median_kn: {type: [number, 'null']}
        p90_kn: {type: [number, 'null']}
        p95_kn: {type: [number, 'null']}
        p99_kn: {type: [number, 'null']}
        p999_kn: {type: [number, 'null']}
        probability_above_threshold: {type: number, minimum: 0, maximum: 1}
        expected_welds_above_threshold: {type: [number, 'null'], minimum: 0}
        log_residual_mean: {type: number, description: 'm_V, mean of ln F − ln(γ̂·V·θ) over the welds.'}
        log_residual_sd: {type: number, minimum: 0, description: 's_V (divisor n − 1).'}
        residual_welds: {type: integer, minimum: 0, description: Welds with residuals at the speed used (the fewer of the two when interpolating).}
        residual_speeds_kmh: {type: array, minItems: 1, maxItems: 2, items: {type: number}, description: The one or two population speeds m_V and s_V come from.}
    ForecastSpeedBootstrap:
      description: 95 % percentile interval over the bootstrap resamples of the with-scatter P(F > threshold).
      type: object
      additionalProperties: false
      required: [probability_above_threshold_ci95_low, probability_above_threshold_ci95_high]
      properties:
        probability_above_threshold_ci95_low: {type: number, minimum: 0, maximum: 1}
        probability_above_threshold_ci95_high: {type: number, minimum: 0, maximum: 1}
    ForecastGammaBootstrap:
      description: The population's pooled γ̂ (forward, all points) with its 95 % bootstrap percentile interval.
      type: object
      additionalProperties: false
      required: [resamples, seed, gamma_kn_per_mps_mrad, gamma_ci95_low_kn_per_mps_mrad, gamma_ci95_high_kn_per_mps_mrad]
      properties:
        resamples: {type: integer, minimum: 1}
        seed: {type: integer, minimum: 0}
        gamma_kn_per_mps_mrad: {type: number, exclusiveMinimum: 0}
        gamma_ci95_low_kn_per_mps_mrad: {type: [number, 'null']}
        gamma_ci95_high_kn_per_mps_mrad: {type: [number, 'null']}
    ForecastGammaByRailProfile:
      description: γ of the population's welds on one rail profile; the interval from the bootstrap of the request (null with 0 resamples or fewer than 30 welds with results).
      type: object
      additionalProperties: false
      required: [rail_profile, welds_with_results, gamma_kn_per_mps_mrad, gamma_ci95_low_kn_per_mps_mrad, gamma_ci95_high_kn_per_mps_mrad]
      properties:
        rail_profile: {type: string}
        welds_with_results: {type: integer, minimum: 1}
        gamma_kn_per_mps_mrad: {type: [number, 'null']}
        gamma_ci95_low_kn_per_mps_mrad: {type: [number, 'null']}
        gamma_ci95_high_kn_per_mps_mrad: {type: [number, 'null']}
    ForecastPopulation:
      description: The welds γ, the scatter and the bootstrap come from.
      type: object
      additionalProperties: false
      required: [scope, section_id, rail_profile, welds_with_results]
      properties:
        scope: {type: string, enum: [network, section, rail_profile]}
        section_id: {type: [string, 'null']}
        rail_profile: {type: [string, 'null']}
        welds_with_results: {type: integer, minimum: 0}
    ForecastMethods:
      description: One sentence per method.
      type: object
      additionalProperties: false
      required: [force, force_with_scatter, bootstrap]
      properties:
        force: {type: string, description: 'The paper''s Section 8 algebra (each speed''s force, probability_above_threshold, expected_welds_above_threshold, density).'}
        force_with_scatter: {type: string}
        bootstrap: {type: string}
    Forecast:
      description: The lognormal force distribution per speed forecast from inclination statistics (Section 8), with and without the welds' scatter about the regression.
      type: object
      additionalProperties: false
      required: [gamma_kn_per_mps_mrad, gamma_source, threshold_kn, welds, dispersion_source, inclination, speeds, network_welds_with_results,
                 methods, population, gamma_bootstrap, gamma_by_rail_profile]
      properties:
        gamma_kn_per_mps_mrad: {type: number, exclusiveMinimum: 0}
        gamma_source:
          type: string
          enum: [request, network_pooled_fit, population_pooled_fit, paper_default]
          description: 'population_pooled_fit: the pooled fit of the section or rail profile asked for.'
        threshold_kn: {type: number, exclusiveMinimum: 0}
        welds: {type: [integer, 'null'], minimum: 1}
        dispersion_source: {type: string, enum: [sd, cov, table2_cov]}
        inclination: {$ref: '#/components/schemas/ForecastDistributionMrad'}
        speeds: {type: array, items: {$ref: '#/components/schemas/ForecastSpeed'}}
        network_welds_with_results: {type: integer, minimum: 0}
        methods: {$ref: '#/components/schemas/ForecastMethods'}
        population: {$ref: '#/components/schemas/ForecastPopulation'}
        gamma_bootstrap:
          description: 'null: bootstrap_resamples = 0 or no with-scatter forecast.'
          oneOf: [{type: 'null'}, {$ref: '#/components/schemas/ForecastGammaBootstrap'}]
        gamma_by_rail_profile:
          description: One entry per rail profile when the population has welds with results on two or more; else empty.
          type: array
          items: {$ref: '#/components/schemas/ForecastGammaByRailProfile'}
    Status:
      type: object
      additionalProperties: false
      required: [status]
      properties:
        status: {type: string}
    FieldError:
      type: object
      additionalProperties: false
      required: [reason]
      properties:
        field: {type: string}
        row: {type: integer, minimum: 1}
        index: {type: integer, minimum: 0}
        reason: {type: string}
    Problem:
      type: object
      additionalProperties: false
      required: [type, title, status, detail, errors]
      properties:
        type: {type: string}
        title: {type: string}
        status: {type: integer}
        detail: {type: string}
        errors:
          type: array
          items: {$ref: '#/components/schemas/FieldError'}
    TrackModel:
      type: object
      additionalProperties: false
      required: [section_id, line_speed_kmh, rail, vehicle, track, hertz_stiffness_n_per_m, resonance_hz, ramp_inclination_mrad, ramps, spectra]
      properties:
        section_id: {type: string}
        line_speed_kmh: {type: number}
        rail: {type: string}
        vehicle: {$ref: '#/components/schemas/VehicleParams'}
        track: {$ref: '#/components/schemas/TrackParams'}
        hertz_stiffness_n_per_m: {type: number}
        resonance_hz: {type: [number, 'null'], description: The wheel-on-track resonance (Fig. 3's low peak).}
        ramp_inclination_mrad: {type: number}
        ramps:
          type: array
          description: 25 mm ramps at every speed, then 400 mm ramps.
          items: {$ref: '#/components/schemas/RampPeaks'}
        spectra:
          type: array
          description: The section's support (factor 1), then ×1.5, then ×0.5.
          items:
            type: object
            additionalProperties: false
            required: [support_factor, support_stiffness_n_per_m2, frequencies_hz, force_per_irregularity_n_per_m, peaks_hz]
            properties:
              support_factor: {type: number}
              support_stiffness_n_per_m2: {type: number}
              frequencies_hz: {type: array, items: {type: number}}
              force_per_irregularity_n_per_m: {type: array, items: {type: number}}
              peaks_hz: {type: array, items: {type: number}, description: Every local maximum, lowest first.}
    RampPeaks:
      description: P1 and P2 of one ramp at one speed (dynamic force, static load excluded), as `weldforce ramp --format json` prints them.
      type: object
      additionalProperties: false
      required: [basis_mm, speed_kmh, p1_kn, p1_time_ms, p2_kn, p2_time_ms, max_force_kn, min_force_kn]
      properties:
        basis_mm: {type: number}
        speed_kmh: {type: number}
        p1_kn: {type: number}
        p1_time_ms: {type: number}
        p2_kn: {type: [number, 'null']}
        p2_time_ms: {type: [number, 'null']}
        max_force_kn: {type: number, description: Largest force of the record (the ramp and one period T₂ after it).}
        min_force_kn: {type: number}
    VehicleParams:
      type: object
      additionalProperties: false
      required: [wheel_load_n, wheel_radius_m, railhead_radius_m, wheel_mass_kg, primary_stiffness_n_per_m, hertz_stiffness_n_per_m]
      properties:
        wheel_load_n: {type: number}
        wheel_radius_m: {type: number}
        railhead_radius_m: {type: number}
        wheel_mass_kg: {type: number}
        primary_stiffness_n_per_m: {type: number}
        hertz_stiffness_n_per_m: {type: [number, 'null'], description: 'null: derived from Eq. 36.'}
    TrackParams:
      type: object
      additionalProperties: false
      description: >-
        The effective track parameters (SI). The support is a single layer (impedance
        k_f + c_f·s per metre) when sleeper_mass_kg_per_m is 0, otherwise two layers: the rail
        pad (support_stiffness/support_damping) in series with the sleeper mass on ballast.
        The paper's track is the undamped single layer (every support-layer field 0).
      required: [bending_stiffness_n_m2, rail_mass_kg_per_m, support_stiffness_n_per_m2,
                 support_damping_n_s_per_m2, sleeper_mass_kg_per_m, ballast_stiffness_n_per_m2,
                 ballast_damping_n_s_per_m2]
      properties:
        bending_stiffness_n_m2: {type: number}
        rail_mass_kg_per_m: {type: number}
        support_stiffness_n_per_m2: {type: number}
        support_damping_n_s_per_m2: {type: number}
        sleeper_mass_kg_per_m: {type: number}
        ballast_stiffness_n_per_m2: {type: number}
        ballast_damping_n_s_per_m2: {type: number}
    VehicleOverrides:
      type: object
      additionalProperties: false
      description: Overrides of single vehicle parameters (SI); defaults are the paper's Table 1.
      properties:
        wheel_load_n: {type: number, minimum: 1000, maximum: 1000000}
        wheel_radius_m: {type: number, minimum: 0.1, maximum: 2}
        railhead_radius_m: {type: number, minimum: 0.05, maximum: 5}
        wheel_mass_kg: {type: number, minimum: 10, maximum: 100000}
        primary_stiffness_n_per_m: {type: number, minimum: 1000, maximum: 1.0e+10}
        hertz_stiffness_n_per_m: {type: number, minimum: 1.0e+7, maximum: 1.0e+12, description: 'Omitted: derived from Eq. 36.'}
    TrackOverrides:
      type: object
      additionalProperties: false
      description: Overrides of single track parameters (SI); defaults are those of the rail preset.
      properties:
        bending_stiffness_n_m2: {type: number, minimum: 10000, maximum: 1.0e+9}
        rail_mass_kg_per_m: {type: number, minimum: 5, maximum: 500}
        support_stiffness_n_per_m2:
          type: number
          minimum: 100000
          maximum: 1.0e+11
          description: Support stiffness per metre of rail; the rail pad's when sleeper_mass_kg_per_m > 0.
        support_damping_n_s_per_m2:
          type: number
          minimum: 0
          maximum: 1.0e+8
          description: Support viscous damping per metre of rail; the rail pad's when sleeper_mass_kg_per_m > 0.
        sleeper_mass_kg_per_m:
          type: number
          minimum: 0
          maximum: 5000
          description: Sleeper mass per metre of rail; > 0 makes the support two-layer (needs ballast_stiffness_n_per_m2 > 0).
        ballast_stiffness_n_per_m2:
          type: number
          minimum: 0
          maximum: 1.0e+11
          description: Ballast stiffness per metre of rail under the sleepers (two-layer only).
        ballast_damping_n_s_per_m2:
          type: number
          minimum: 0
          maximum: 1.0e+8
          description: Ballast viscous damping per metre of rail (two-layer only).
        preset:
          type: string
          enum: [paper, ballasted-concrete, slab]
          description: >-
            Support model preset (README "Track models" gives the values and their sources). It
            sets every support field, keeps the rail's bending stiffness and mass, and the other
            fields of this object apply on top. A new `rail` resets the support to `paper`.
    SectionCreate:
      type: object
      additionalProperties: false
      required: [section_id, name, line_speed_kmh]
      properties:
        section_id: {$ref: '#/components/schemas/Id'}
        name: {type: string, minLength: 1, maxLength: 200}
        line_speed_kmh: {type: number, minimum: 10, maximum: 400}
        rail: {type: string, enum: ["54E1", "60E1"], default: "54E1"}
        track: {$ref: '#/components/schemas/TrackOverrides'}
        vehicle: {$ref: '#/components/schemas/VehicleOverrides'}
        contact_model: {$ref: '#/components/schemas/ContactChoice'}
        levels: {$ref: '#/components/schemas/LevelsInput'}
    SectionPatch:
      type: object
      additionalProperties: false
      properties:
        name: {type: string, minLength: 1, maxLength: 200}
        line_speed_kmh: {type: number, minimum: 10, maximum: 400}
        rail: {type: string, enum: ["54E1", "60E1"]}
        track: {$ref: '#/components/schemas/TrackOverrides'}
        vehicle: {$ref: '#/components/schemas/VehicleOverrides'}
        contact_model:
          allOf: [{$ref: '#/components/schemas/ContactChoice'}]
          description: Absent leaves the contact law unchanged; null returns to the service's default. A change of the law the section computes with requeues its measurements; naming the default it already follows stores the choice and queues nothing.
        levels:
          allOf: [{$ref: '#/components/schemas/LevelsInput'}]
          description: Absent leaves the levels unchanged; null returns to the service's default. Levels are read from stored results, so a change recomputes nothing.
    LevelsInput:
      type: [object, 'null']
      additionalProperties: false
      description: >-
        Intervention levels of the section's welds at its line speed. `basis` qi (default) or daf;
        thresholds left out keep the basis's defaults (qi 0.8 / 1.0 / 1.5, daf 1.5 / 2.0 / 2.5); they
        must be positive and strictly increasing (otherwise 422 naming `levels`). Null or absent: the
        service's default (`serve --qi-levels` / `--daf-levels`).
      properties:
        basis: {type: string, enum: [qi, daf]}
        alert: {type: number, exclusiveMinimum: 0}
        intervention: {type: number, exclusiveMinimum: 0}
        immediate: {type: number, exclusiveMinimum: 0}
    LevelScheme:
      type: object
      additionalProperties: false
      required: [basis, alert, intervention, immediate]
      description: 'Thresholds (inclusive lower bounds) of the levels on `basis`: a weld is `alert` from `alert` on, `intervention` from `intervention` on, `immediate` from `immediate` on, `ok` below `alert`.'
      properties:
        basis: {type: string, enum: [qi, daf]}
        alert: {type: number}
        intervention: {type: number}
        immediate: {type: number}
    Level:
      type: string
      enum: [ok, alert, intervention, immediate]
      description: 'Intervention level (guidance, not a standard): ok — nothing to do; alert — monitor, measure again next campaign; intervention — plan grinding; immediate — act now (grind, or restrict speed until then).'
    LevelCounts:
      type: object
      additionalProperties: false
      required: [ok, alert, intervention, immediate]
      properties:
        ok: {type: integer, minimum: 0}
        alert: {type: integer, minimum: 0}
        intervention: {type: integer, minimum: 0}
        immediate: {type: integer, minimum: 0}
    ProjectedLevelDates:
      type: object
      additionalProperties: false
      required: [alert, intervention, immediate]
      description: 'When the least-squares line of the level basis (QI by default) over the weld''s measurements reaches each level (YYYY-MM-DD, UTC). Null if the latest measurement is at that level already, if the line is flat or falling, without a trend, or more than 100 years out. A date before today means the line says the weld is there already: measure it again.'
      properties:
        alert: {type: [string, 'null'], format: date}
        intervention: {type: [string, 'null'], format: date}
        immediate: {type: [string, 'null'], format: date}
    Trend:
      type: object
      additionalProperties: false
      required: [measurements, span_days, inclination_rate_mrad_per_year, force_rate_kn_per_year, qi_rate_per_year, daf_rate_per_year, basis, projected_level_dates]
      description: 'Least-squares rates over the weld''s measurements at the line speed (each over the measurements that have the quantity; null with fewer than two or less than 30 days between first and last). Years of 365.25 days.'
      properties:
        measurements: {type: integer, minimum: 0}
        span_days: {type: number, minimum: 0}
        inclination_rate_mrad_per_year: {type: [number, 'null'], description: 'Rate of max_abs_inclination_25mm_mrad (the QI''s numerator).'}
        force_rate_kn_per_year: {type: [number, 'null'], description: 'Rate of max_abs_force_kn at the line speed (larger of both directions).'}
        qi_rate_per_year: {type: [number, 'null']}
        daf_rate_per_year: {type: [number, 'null']}
        basis: {type: [string, 'null'], enum: [qi, daf, null], description: 'The quantity projected (the levels'' basis); null without its trend.'}
        projected_level_dates: {$ref: '#/components/schemas/ProjectedLevelDates'}
    WeldPoint:
      type: object
      additionalProperties: false
      required: [weld_id, measurement_id, measured_at, max_abs_inclination_mrad, max_abs_inclination_25mm_mrad, max_abs_force_kn, daf, qi, contact_loss, warnings_count, computed_at, level]
      properties:
        weld_id: {type: string}
        measurement_id: {type: string}
        measured_at: {$ref: '#/components/schemas/Timestamp'}
        max_abs_inclination_mrad: {type: number}
        max_abs_inclination_25mm_mrad: {type: number}
        max_abs_force_kn: {type: [number, 'null']}
        daf: {type: [number, 'null']}
        qi: {type: [number, 'null']}
        contact_loss: {type: [boolean, 'null']}
        warnings_count: {type: [integer, 'null'], minimum: 0}
        computed_at: {type: [string, 'null']}
        level: {type: [string, 'null'], enum: [ok, alert, intervention, immediate, null]}
    WeldDetail:
      type: object
      additionalProperties: false
      required: [section_id, line_speed_kmh, levels, weld_id, measurement_id, measured_at, position_km, rail_side, measurement_count, max_abs_inclination_25mm_mrad, max_abs_force_kn, daf, qi, contact_loss, contact_model, contact_loss_ms, computed_at, warnings_count, stale, level, reaching_level_date, measurements, trend]
      description: One weld as the maintenance list shows it (its latest measurement at the line speed), with every measurement oldest first and its trend.
      properties:
        section_id: {type: string}
        line_speed_kmh: {type: number}
        levels: {$ref: '#/components/schemas/LevelScheme'}
        weld_id: {type: string}
        measurement_id: {type: string}
        measured_at: {$ref: '#/components/schemas/Timestamp'}
        position_km: {type: [number, 'null']}
        rail_side: {type: [string, 'null']}
        measurement_count: {type: integer, minimum: 1}
        max_abs_inclination_25mm_mrad: {type: number}
        max_abs_force_kn: {type: [number, 'null']}
        daf: {type: [number, 'null']}
        qi: {type: [number, 'null']}
        contact_loss: {type: [boolean, 'null']}
        contact_model: {type: [string, 'null'], enum: [linear, hertz, null]}
        contact_loss_ms: {type: [number, 'null'], minimum: 0}
        computed_at: {type: [string, 'null']}
        warnings_count: {type: [integer, 'null'], minimum: 0}
        stale: {type: boolean}
        level: {type: [string, 'null'], enum: [ok, alert, intervention, immediate, null]}
        reaching_level_date: {type: 'null'}
        measurements:
          type: array
          items: {$ref: '#/components/schemas/WeldPoint'}
        trend: {$ref: '#/components/schemas/Trend'}
    ContactChoice:
      type: [string, 'null']
      enum: [linear, hertz, auto, null]
      description: >-
        The section's contact law: `linear` (the paper's linearised spring, Eq. 36), `hertz` (the
        nonlinear Hertz law with loss of contact) or `auto` (linear, recomputed with hertz where the
        linear result leaves its validity: DAF > 2 or a dynamic force below −Q). Null or absent: the
        service's default (`serve --contact`, default auto). Any other value is a 422 naming the
        field `contact_model`.
    ContactModel:
      type: string
      enum: [linear, hertz]
      description: The contact law that produced a result's numbers.
    Section:
      type: object
      additionalProperties: false
      required: [section_id, name, line_speed_kmh, rail, vehicle, track, contact_model, levels, created_at, updated_at]
      properties:
        section_id: {$ref: '#/components/schemas/Id'}
        name: {type: string}
        line_speed_kmh: {type: number}
        rail: {type: string}
        vehicle: {$ref: '#/components/schemas/VehicleParams'}
        track: {$ref: '#/components/schemas/TrackParams'}
        contact_model: {$ref: '#/components/schemas/ContactChoice'}
        levels:
          allOf: [{$ref: '#/components/schemas/LevelsInput'}]
          description: The section's own levels (all four fields); null = the service's default.
        created_at: {$ref: '#/components/schemas/Timestamp'}
        updated_at: {$ref: '#/components/schemas/Timestamp'}
    SectionDetail:
      type: object
      additionalProperties: false
      required: [section_id, name, line_speed_kmh, rail, vehicle, track, contact_model, levels, created_at, updated_at, measurement_count, weld_count, effective_levels, welds_per_level]
      properties:
        section_id: {$ref: '#/components/schemas/Id'}
        name: {type: string}
        line_speed_kmh: {type: number}
        rail: {type: string}
        vehicle: {$ref: '#/components/schemas/VehicleParams'}
        track: {$ref: '#/components/schemas/TrackParams'}
        contact_model: {$ref: '#/components/schemas/ContactChoice'}
        levels:
          allOf: [{$ref: '#/components/schemas/LevelsInput'}]
          description: The section's own levels (all four fields); null = the service's default.
        created_at: {$ref: '#/components/schemas/Timestamp'}
        updated_at: {$ref: '#/components/schemas/Timestamp'}
        measurement_count: {type: integer, minimum: 0}
        weld_count: {type: integer, minimum: 0}
        effective_levels: {$ref: '#/components/schemas/LevelScheme'}
        welds_per_level:
          allOf: [{$ref: '#/components/schemas/LevelCounts'}]
          description: Welds per level at the line speed (latest measurements); welds not yet computed count in none.
    SectionPatched:
      type: object
      additionalProperties: false
      required: [section_id, name, line_speed_kmh, rail, vehicle, track, contact_model, levels, created_at, updated_at, recompute_job_id]
      properties:
        section_id: {$ref: '#/components/schemas/Id'}
        name: {type: string}
        line_speed_kmh: {type: number}
        rail: {type: string}
        vehicle: {$ref: '#/components/schemas/VehicleParams'}
        track: {$ref: '#/components/schemas/TrackParams'}
        contact_model: {$ref: '#/components/schemas/ContactChoice'}
        levels:
          allOf: [{$ref: '#/components/schemas/LevelsInput'}]
          description: The section's own levels (all four fields); null = the service's default.
        created_at: {$ref: '#/components/schemas/Timestamp'}
        updated_at: {$ref: '#/components/schemas/Timestamp'}
        recompute_job_id: {type: [string, 'null']}
    SectionPage:
      type: object
      additionalProperties: false
      required: [items, next_cursor]
      properties:
        items:
          type: array
          items: {$ref: '#/components/schemas/Section'}
        next_cursor: {type: [string, 'null']}
    MeasurementIn:
      type: object
      additionalProperties: false
      required: [measurement_id, weld_id, measured_at, sample_interval_mm, heights_mm]
      properties:
        measurement_id: {$ref: '#/components/schemas/Id'}
        weld_id: {type: string, minLength: 1, maxLength: 128}
        measured_at: {type: string, description: RFC 3339.}
        position_km: {type: [number, 'null']}
        rail_side: {type: [string, 'null'], enum: [left, right, null]}
        sample_interval_mm: {type: number, minimum: 0.5, maximum: 50}
        x0_mm: {type: number, description: 'Position of the first sample (mm); default 0.'}
        heights_mm:
          type: array
          minItems: 10
          maxItems: 20000
          items: {type: number, minimum: -20, maximum: 20}
    MeasurementBatch:
      type: object
      additionalProperties: false
      required: [measurements]
      properties:
        measurements:
          type: array
          minItems: 1
          items: {$ref: '#/components/schemas/MeasurementIn'}
    IngestAccepted:
      type: object
      additionalProperties: false
      required: [job_id, section_id, accepted_ids, created, duplicate_ids]
      properties:
        job_id: {type: string}
        section_id: {type: string}
        accepted_ids:
          type: array
          items: {type: string}
        created: {type: integer, minimum: 0}
        duplicate_ids:
          type: array
          items: {type: string}
    SpeedResult:
      type: object
      additionalProperties: false
      required: [speed_kmh, direction, max_force_kn, min_force_kn, max_abs_force_kn, time_of_max_ms, position_of_max_mm, daf, contact_loss, contact_model, contact_loss_ms, outside_linear_range, qi]
      properties:
        speed_kmh: {type: number}
        direction: {type: string, enum: [forward, reverse]}
        max_force_kn: {type: number}
        min_force_kn: {type: number}
        max_abs_force_kn: {type: number, minimum: 0}
        time_of_max_ms: {type: number}
        position_of_max_mm: {type: number}
        daf: {type: number}
        contact_loss: {type: boolean, description: 'The wheel leaves the rail: with hertz a time without contact (contact_loss_ms > 0), with linear a minimum force below −Q (where that law no longer holds).'}
        contact_model: {$ref: '#/components/schemas/ContactModel'}
        contact_loss_ms: {type: number, minimum: 0, description: 'Time without contact (ms): with hertz the time the contact force is zero (min_force_kn is then exactly −Q); with linear the time the linear force is below −Q.'}
        outside_linear_range: {type: boolean, description: 'DAF above 2, outside the range where the linearised spring is reliable (Eq. 37).'}
        qi: {type: number, minimum: 0}
    Measurement:
      type: object
      additionalProperties: false
      required: [measurement_id, section_id, weld_id, measured_at, position_km, rail_side, sample_interval_mm, x0_mm, samples, max_abs_inclination_mrad, max_abs_inclination_25mm_mrad, line_speed_kmh, line_speed_qi, computed_at, created_at, warnings, model_fingerprint, stale, status, job_id, error, results, level]
      properties:
        measurement_id: {type: string}
        section_id: {type: string}
        weld_id: {type: string}
        measured_at: {$ref: '#/components/schemas/Timestamp'}
        position_km: {type: [number, 'null']}
        rail_side: {type: [string, 'null']}
        sample_interval_mm: {type: number}
        x0_mm: {type: number}
        samples: {type: integer}
        max_abs_inclination_mrad: {type: number, minimum: 0}
        max_abs_inclination_25mm_mrad: {type: number, minimum: 0}
        line_speed_kmh: {type: [number, 'null'], description: Line speed of the current results.}
        line_speed_qi: {type: [number, 'null'], description: QI at that line speed.}
        computed_at: {type: [string, 'null']}
        created_at: {$ref: '#/components/schemas/Timestamp'}
        warnings:
          type: [array, 'null']
          description: >-
            Data-quality warnings of the record, found at upload (they never reject it), ordered by
            position; empty when clean. Null only for a measurement stored before the warnings
            existed that the start-up check has not reached (not checked).
          items: {$ref: '#/components/schemas/QualityWarning'}
        model_fingerprint:
          type: [string, 'null']
          pattern: '^[0-9a-f]{16}$'
          description: >-
            Fingerprint of the model the current `results` were computed with (engine version, every
            model parameter of the section, the service's smoothing and QI table). Null while not
            computed, and for results computed before fingerprints existed.
        stale:
          type: boolean
          description: >-
            True when the current `results` were computed by another model than the section's
            current one (an upgrade, a changed service default, or a section change): they are shown
            until the recomputation, queued in the background, writes new ones (`status` is then that
            computation's). False while not computed.
        status: {type: string, enum: [computed, queued, running, failed]}
        job_id: {type: [string, 'null']}
        error: {type: [string, 'null']}
        level: {type: [string, 'null'], enum: [ok, alert, intervention, immediate, null], description: 'The weld''s intervention level by this measurement at the line speed (QI at line_speed_kmh, or the larger DAF there, by the section''s levels); null until computed.'}
        results:
          type: array
          items: {$ref: '#/components/schemas/SpeedResult'}
    QualityWarning:
      type: object
      additionalProperties: false
      required: [code, position_mm, detail]
      description: One data-quality warning of a measured profile.
      properties:
        code:
          type: string
          enum: [spike, not_chord_referenced, irregular_spacing, flat_run, off_centre]
          description: >-
            spike: an isolated sample far from the median of its neighbours;
            not_chord_referenced: the record's ends are far from zero;
            irregular_spacing: the uploaded x positions are uneven (within the accepted 1 %);
            flat_run: a run of identical samples (flat-lined or clipped);
            off_centre: the weld (the largest irregularity) is not near the middle of the record.
        position_mm: {type: number, description: 'Profile x (as uploaded) where it is (mm).'}
        detail: {type: string, description: What was found, in words with the numbers.}
    History:
      type: object
      additionalProperties: false
      required: [measurement_id, speed_kmh, direction, contact_model, t_ms, force_kn, wheel_mm, rail_mm, excitation_mm, geometry]
      properties:
        measurement_id: {type: string}
        speed_kmh: {type: number}
        direction: {type: string, enum: [forward, reverse]}
        contact_model:
          allOf: [{$ref: '#/components/schemas/ContactModel'}]
          description: The contact law of these histories, chosen as for the stored result at this speed and direction under the section's contact law (under auto, hertz where the linear result is not valid).
        t_ms: {type: array, items: {type: number}}
        force_kn: {type: array, items: {type: number}}
        wheel_mm: {type: array, items: {type: number}}
        rail_mm: {type: array, items: {type: number}}
        excitation_mm: {type: array, items: {type: number}}
        geometry:
          type: object
          additionalProperties: false
          required: [x_mm, raw_mm, smoothed_mm]
          properties:
            x_mm: {type: array, items: {type: number}}
            raw_mm: {type: array, items: {type: number}}
            smoothed_mm:
              description: The running average per sample of x_mm; null at the ends, where its whole window does not fit inside the record.
              type: array
              items: {type: [number, 'null']}
    TaskError:
      type: object
      additionalProperties: false
      required: [measurement_id, status, attempts, reason]
      properties:
        measurement_id: {type: string}
        status: {type: string, enum: [queued, running, failed]}
        attempts: {type: integer}
        reason: {type: string}
    Job:
      type: object
      additionalProperties: false
      required: [job_id, kind, section_id, status, total, done, failed, created_at, updated_at, finished_at, errors]
      properties:
        job_id: {type: string}
        kind: {type: string, enum: [ingest, recompute]}
        section_id: {type: string}
        status: {type: string, enum: [queued, running, succeeded, failed]}
        total: {type: integer, minimum: 0}
        done: {type: integer, minimum: 0}
        failed: {type: integer, minimum: 0}
        created_at: {$ref: '#/components/schemas/Timestamp'}
        updated_at: {$ref: '#/components/schemas/Timestamp'}
        finished_at: {type: [string, 'null']}
        errors:
          type: array
          items: {$ref: '#/components/schemas/TaskError'}
    WeldRow:
      type: object
      additionalProperties: false
      required: [weld_id, measurement_id, measured_at, position_km, rail_side, measurement_count, max_abs_inclination_25mm_mrad, max_abs_force_kn, daf, qi, contact_loss, contact_model, contact_loss_ms, computed_at, warnings_count, stale, level, reaching_level_date]
      properties:
        weld_id: {type: string}
        measurement_id: {type: string}
        measured_at: {$ref: '#/components/schemas/Timestamp'}
        position_km: {type: [number, 'null']}
        rail_side: {type: [string, 'null']}
        measurement_count: {type: integer, minimum: 1}
        max_abs_inclination_25mm_mrad: {type: number}
        max_abs_force_kn: {type: [number, 'null']}
        daf: {type: [number, 'null']}
        qi: {type: [number, 'null']}
        contact_loss: {type: [boolean, 'null']}
        contact_model: {type: [string, 'null'], enum: [linear, hertz, null], description: 'The contact law that produced max_abs_force_kn (the result of the direction with the larger force at the speed; ties go to hertz). Null until computed.'}
        contact_loss_ms: {type: [number, 'null'], minimum: 0, description: 'The longer time without contact of the two directions at the speed (ms); see SpeedResult.contact_loss_ms. Null until computed.'}
        computed_at: {type: [string, 'null']}
        warnings_count: {type: [integer, 'null'], minimum: 0, description: 'Data-quality warnings of the latest measurement (GET /api/v1/measurements/{id} lists them); null while not checked.'}
        stale: {type: boolean, description: 'The results of the latest measurement were computed by an older model than the section''s current one and are being recomputed (see Measurement.stale); false while not computed.'}
        level: {type: [string, 'null'], enum: [ok, alert, intervention, immediate, null], description: 'The weld''s intervention level at the listed speed (the line speed by default) by the section''s levels (see WeldPage.levels); null until computed.'}
        reaching_level_date: {type: [string, 'null'], format: date, description: 'With reaching_level: when the weld''s trend reaches that level (YYYY-MM-DD; see ProjectedLevelDates). Null otherwise.'}
    WeldPage:
      type: object
      additionalProperties: false
      required: [section_id, speed_kmh, sort, levels, items, next_cursor, stale_measurements]
      properties:
        section_id: {type: string}
        speed_kmh: {type: number}
        sort: {type: string}
        levels: {$ref: '#/components/schemas/LevelScheme'}
        items:
          type: array
          items: {$ref: '#/components/schemas/WeldRow'}
        next_cursor: {type: [string, 'null']}
        stale_measurements: {type: integer, minimum: 0, description: 'Welds of the section (all pages, whatever the filters) whose listed measurement has stale results (rows with stale true), being recomputed.'}
    TokenCreate:
      type: object
      additionalProperties: false
      required: [scope]
      properties:
        scope: {type: string, enum: [ingest, read, admin]}
        name: {type: string, maxLength: 200}
    TokenInfo:
      type: object
      additionalProperties: false
      required: [token_id, name, scope, created_at, revoked_at]
      properties:
        token_id: {type: string}
        name: {type: string}
        scope: {type: string, enum: [ingest, read, admin]}
        created_at: {$ref: '#/components/schemas/Timestamp'}
        revoked_at: {type: [string, 'null']}
    TokenCreated:
      type: object
      additionalProperties: false
      required: [token, token_id, name, scope, created_at, revoked_at]
      properties:
        token: {type: string}
        token_id: {type: string}
        name: {type: string}
        scope: {type: string, enum: [ingest, read, admin]}
        created_at: {$ref: '#/components/schemas/Timestamp'}
        revoked_at: {type: 'null'}
    TokenList:
      type: object
      additionalProperties: false
      required: [items]
      properties:
        items:
          type: array
          items: {$ref: '#/components/schemas/TokenInfo'}
