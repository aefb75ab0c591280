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
    For read endpoints the token may instead come from the HttpOnly cookie `weldforce_token`
    (the dashboard). With the service's `--public-read` flag, read endpoints need no token.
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
        '503': {$ref: '#/components/responses/Problem'}
  /openapi.yaml:
    get:
      tags: [operations]
      summary: This document.
      operationId: openapi
      security: []
      responses:
        '200':
          description: The OpenAPI document.
          content:
            application/yaml:
              schema: {type: string}
  /metrics:
    get:
      tags: [operations]
      summary: Prometheus metrics (text format 0.0.4).
      description: |
        `weldforce_http_requests_total{method,route,status}`, `weldforce_measurements_ingested_total`,
        `weldforce_measurements_computed_total`, `weldforce_computations_failed_total`,
        `weldforce_computation_seconds` (histogram, one measurement at all speeds and directions),
        `weldforce_jobs{status}` and `weldforce_tasks{status}` (gauges read from the database).
      operationId: metrics
      security: []
      responses:
        '200':
          description: Metrics.
          content:
            text/plain:
              schema: {type: string}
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
        '409': {$ref: '#/components/responses/Problem'}
        '413': {$ref: '#/components/responses/Problem'}
        '415': {$ref: '#/components/responses/Problem'}
        '422': {$ref: '#/components/responses/Problem'}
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
    patch:
      tags: [sections]
      summary: Change a section (admin). A change of parameters or line speed re-queues its welds.
      description: |
        Every field is optional. A new `rail` resets the track parameters to that preset; `track`
        overrides in the same body apply on top. When the model parameters or the line speed change,
        one `recompute` job is queued for every stored measurement of the section.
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
        '413': {$ref: '#/components/responses/Problem'}
        '415': {$ref: '#/components/responses/Problem'}
        '422': {$ref: '#/components/responses/Problem'}
  /api/v1/sections/{section_id}/measurements:
    parameters:
      - {$ref: '#/components/parameters/section_id'}
    post:
      tags: [measurements]
      summary: Upload a batch of measurements (ingest).
      description: |
        A batch is atomic: every measurement is stored, or none and the answer lists every bad item
        (`index` for JSON, `row` for CSV/RAILPROF) with its reason. `measurement_id` is the client's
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
        '409': {$ref: '#/components/responses/Problem'}
        '413': {$ref: '#/components/responses/Problem'}
        '415': {$ref: '#/components/responses/Problem'}
        '422': {$ref: '#/components/responses/Problem'}
  /api/v1/sections/{section_id}/welds:
    parameters:
      - {$ref: '#/components/parameters/section_id'}
    get:
      tags: [sections]
      summary: The maintenance list (read) — one row per weld (its latest measurement), worst first.
      operationId: listWelds
      parameters:
        - {name: speed_kmh, in: query, required: false, description: 'Speed of the listed results; default the line speed. Must be a computed speed.', schema: {type: number}}
        - {name: sort, in: query, required: false, description: 'max_abs_force_kn, qi, weld_id, measured_at or position_km; prefix - for descending. Default -max_abs_force_kn.', schema: {type: string}}
        - {name: qi_gt, in: query, required: false, schema: {type: number}}
        - {name: force_gt_kn, in: query, required: false, schema: {type: number}}
        - {name: contact_loss, in: query, required: false, schema: {type: boolean}}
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
  /api/v1/measurements/{measurement_id}/history:
    parameters:
      - {$ref: '#/components/parameters/measurement_id'}
    get:
      tags: [measurements]
      summary: Force, wheel and rail time histories of one overpass, and the geometry (read).
      operationId: getHistory
      parameters:
        - {name: speed_kmh, in: query, required: true, schema: {type: number, minimum: 5, maximum: 500}}
        - {name: direction, in: query, required: false, schema: {type: string, enum: [forward, reverse], default: forward}}
        - {name: points, in: query, required: false, schema: {type: integer, minimum: 2, maximum: 20000, default: 1000}}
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
        '422': {$ref: '#/components/responses/Problem'}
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
        '415': {$ref: '#/components/responses/Problem'}
        '422': {$ref: '#/components/responses/Problem'}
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
      description: A read token in an HttpOnly SameSite cookie; accepted on read endpoints only.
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
    cursor:
      name: cursor
      in: query
      required: false
      description: Opaque; the `next_cursor` of the previous page.
      schema: {type: string}
  responses:
    Problem:
      description: An RFC 9457 problem.
      content:
        application/problem+json:
          schema: {$ref: '#/components/schemas/Problem'}
  schemas:
    Id:
      type: string
      pattern: '^[A-Za-z0-9][A-Za-z0-9._:-]{0,127}$'
    Timestamp:
      type: string
      description: RFC 3339, UTC, whole seconds.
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
      required: [bending_stiffness_n_m2, rail_mass_kg_per_m, support_stiffness_n_per_m2]
      properties:
        bending_stiffness_n_m2: {type: number}
        rail_mass_kg_per_m: {type: number}
        support_stiffness_n_per_m2: {type: number}
    VehicleOverrides:
      type: object
      additionalProperties: false
      description: Overrides of single vehicle parameters (SI); defaults are the paper's Table 1.
      properties:
        wheel_load_n: {type: number, minimum: 1000, maximum: 1000000}
        wheel_radius_m: {type: number, minimum: 0.1, maximum: 2}
        railhead_radius_m: {type: number, minimum: 0.05, maximum: 5}
        wheel_mass_kg: {type: number, minimum: 10, maximum: 100000}
        primary_stiffness_n_per_m: {type: number, minimum: 1000, maximum: 1.0e10}
        hertz_stiffness_n_per_m: {type: number, minimum: 1.0e7, maximum: 1.0e12, description: 'Omitted: derived from Eq. 36.'}
    TrackOverrides:
      type: object
      additionalProperties: false
      description: Overrides of single track parameters (SI); defaults are those of the rail preset.
      properties:
        bending_stiffness_n_m2: {type: number, minimum: 10000, maximum: 1.0e9}
        rail_mass_kg_per_m: {type: number, minimum: 5, maximum: 500}
        support_stiffness_n_per_m2: {type: number, minimum: 100000, maximum: 1.0e11}
    SectionCreate:
      type: object
      additionalProperties: false
      required: [section_id, name, line_speed_kmh]
      properties:
        section_id: {$ref: '#/components/schemas/Id'}
        name: {type: string, minLength: 1, maxLength: 200}
        line_speed_kmh: {type: number, minimum: 5, maximum: 500}
        rail: {type: string, enum: [54E1, 60E1], default: 54E1}
        track: {$ref: '#/components/schemas/TrackOverrides'}
        vehicle: {$ref: '#/components/schemas/VehicleOverrides'}
    SectionPatch:
      type: object
      additionalProperties: false
      properties:
        name: {type: string, minLength: 1, maxLength: 200}
        line_speed_kmh: {type: number, minimum: 5, maximum: 500}
        rail: {type: string, enum: [54E1, 60E1]}
        track: {$ref: '#/components/schemas/TrackOverrides'}
        vehicle: {$ref: '#/components/schemas/VehicleOverrides'}
    Section:
      type: object
      additionalProperties: false
      required: [section_id, name, line_speed_kmh, rail, vehicle, track, created_at, updated_at]
      properties:
        section_id: {$ref: '#/components/schemas/Id'}
        name: {type: string}
        line_speed_kmh: {type: number}
        rail: {type: string}
        vehicle: {$ref: '#/components/schemas/VehicleParams'}
        track: {$ref: '#/components/schemas/TrackParams'}
        created_at: {$ref: '#/components/schemas/Timestamp'}
        updated_at: {$ref: '#/components/schemas/Timestamp'}
    SectionDetail:
      type: object
      additionalProperties: false
      required: [section_id, name, line_speed_kmh, rail, vehicle, track, created_at, updated_at, measurement_count, weld_count]
      properties:
        section_id: {$ref: '#/components/schemas/Id'}
        name: {type: string}
        line_speed_kmh: {type: number}
        rail: {type: string}
        vehicle: {$ref: '#/components/schemas/VehicleParams'}
        track: {$ref: '#/components/schemas/TrackParams'}
        created_at: {$ref: '#/components/schemas/Timestamp'}
        updated_at: {$ref: '#/components/schemas/Timestamp'}
        measurement_count: {type: integer, minimum: 0}
        weld_count: {type: integer, minimum: 0}
    SectionPatched:
      type: object
      additionalProperties: false
      required: [section_id, name, line_speed_kmh, rail, vehicle, track, created_at, updated_at, recompute_job_id]
      properties:
        section_id: {$ref: '#/components/schemas/Id'}
        name: {type: string}
        line_speed_kmh: {type: number}
        rail: {type: string}
        vehicle: {$ref: '#/components/schemas/VehicleParams'}
        track: {$ref: '#/components/schemas/TrackParams'}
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
      required: [speed_kmh, direction, max_force_kn, min_force_kn, max_abs_force_kn, time_of_max_ms, position_of_max_mm, daf, contact_loss, outside_linear_range, qi]
      properties:
        speed_kmh: {type: number}
        direction: {type: string, enum: [forward, reverse]}
        max_force_kn: {type: number}
        min_force_kn: {type: number}
        max_abs_force_kn: {type: number, minimum: 0}
        time_of_max_ms: {type: number}
        position_of_max_mm: {type: number}
        daf: {type: number}
        contact_loss: {type: boolean}
        outside_linear_range: {type: boolean}
        qi: {type: number, minimum: 0}
    Measurement:
      type: object
      additionalProperties: false
      required: [measurement_id, section_id, weld_id, measured_at, position_km, rail_side, sample_interval_mm, x0_mm, samples, max_abs_inclination_mrad, max_abs_inclination_25mm_mrad, line_speed_kmh, line_speed_qi, computed_at, created_at, status, job_id, error, results]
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
        status: {type: string, enum: [computed, queued, running, failed]}
        job_id: {type: [string, 'null']}
        error: {type: [string, 'null']}
        results:
          type: array
          items: {$ref: '#/components/schemas/SpeedResult'}
    History:
      type: object
      additionalProperties: false
      required: [measurement_id, speed_kmh, direction, t_ms, force_kn, wheel_mm, rail_mm, excitation_mm, geometry]
      properties:
        measurement_id: {type: string}
        speed_kmh: {type: number}
        direction: {type: string, enum: [forward, reverse]}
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
            smoothed_mm: {type: array, items: {type: number}}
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
      required: [weld_id, measurement_id, measured_at, position_km, rail_side, measurement_count, max_abs_inclination_25mm_mrad, max_abs_force_kn, daf, qi, contact_loss, computed_at]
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
        computed_at: {type: [string, 'null']}
    WeldPage:
      type: object
      additionalProperties: false
      required: [section_id, speed_kmh, sort, items, next_cursor]
      properties:
        section_id: {type: string}
        speed_kmh: {type: number}
        sort: {type: string}
        items:
          type: array
          items: {$ref: '#/components/schemas/WeldRow'}
        next_cursor: {type: [string, 'null']}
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
