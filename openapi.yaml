openapi: 3.1.0
info:
  title: human-perspective service
  description: 'Learns how an artist''s freehand perspective deviates from analytic perspective and renders meshes with that deviation (SPEC §11). Every error is an RFC 9457 `application/problem+json` document with a precise `detail`. When the server has an API token (`HP_API_TOKEN`), every `/v1` route requires `Authorization: Bearer <token>` (the scheme''s name in any case), and so does `/metrics` (with `HP_METRICS_TOKEN` instead when that is set).'
  version: 0.1.0
servers:
- url: http://127.0.0.1:8080
paths:
  /healthz:
    get:
      summary: Liveness (the process answers).
      operationId: healthz
      responses:
        '200':
          description: Alive.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/StatusView'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '408':
          $ref: '#/components/responses/Timeout'
      security:
      - {}
  /readyz:
    get:
      summary: 'Readiness: the database answers, the training workers (if this replica runs any) can take jobs, and the server is not shutting down.'
      operationId: readyz
      responses:
        '200':
          description: Ready.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/StatusView'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '408':
          $ref: '#/components/responses/Timeout'
        '503':
          $ref: '#/components/responses/Unavailable'
      security:
      - {}
  /metrics:
    get:
      summary: 'Prometheus metrics (request counts and latencies by route, queue depth, jobs by status, training seconds, render slots in use). Requires `Authorization: Bearer` with the metrics token (`HP_METRICS_TOKEN`) when set, else with the API token when there is one.'
      operationId: metrics
      responses:
        '200':
          description: Prometheus text exposition format 0.0.4.
          content:
            text/plain:
              schema:
                type: string
        '401':
          $ref: '#/components/responses/Unauthorized'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '408':
          $ref: '#/components/responses/Timeout'
      security:
      - {}
      - bearer: []
  /openapi.yaml:
    get:
      summary: This document.
      operationId: openapi
      responses:
        '200':
          description: The OpenAPI description.
          content:
            application/yaml:
              schema:
                type: string
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '408':
          $ref: '#/components/responses/Timeout'
      security:
      - {}
  /client/v1/api.js:
    get:
      summary: 'The API''s JavaScript client, an ES module: other frontends import it from here, and so does the studio. Public (no token: it holds no data); revalidated with its `ETag`.'
      operationId: javascriptClient
      parameters:
      - name: If-None-Match
        in: header
        description: The ETag of the copy the client has.
        required: false
        schema:
          type:
          - string
          - 'null'
      responses:
        '200':
          description: The module (docs/javascript-client.md describes it).
          headers:
            Cache-Control:
              schema:
                type: string
              description: '`no-cache`: revalidate every use.'
            ETag:
              schema:
                type: string
              description: Strong validator of the module's content.
          content:
            text/javascript:
              schema:
                type: string
        '304':
          description: The client's copy (If-None-Match) is current.
          headers:
            ETag:
              schema:
                type: string
              description: Strong validator of the module's content.
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '408':
          $ref: '#/components/responses/Timeout'
      security:
      - {}
  /v1/meshes:
    get:
      summary: 'Meshes, oldest first (`order=desc`: newest first).'
      operationId: listMeshes
      parameters:
      - name: limit
        in: query
        description: Items per page.
        required: false
        schema:
          type: integer
          format: int64
          default: 20
          maximum: 100
          minimum: 1
      - name: cursor
        in: query
        description: The `next_cursor` of the previous page (of the same `order`).
        required: false
        schema:
          type: string
      - name: order
        in: query
        description: '`asc`: oldest first (the default); `desc`: newest first.'
        required: false
        schema:
          oneOf:
          - $ref: '#/components/schemas/ListOrder'
          default: asc
      responses:
        '200':
          description: A page of meshes.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Page_Mesh'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '408':
          $ref: '#/components/responses/Timeout'
    post:
      summary: Upload a mesh (OBJ). Content-addressed; uploading the same bytes again returns the existing mesh.
      operationId: createMesh
      parameters:
      - name: Idempotency-Key
        in: header
        description: 'Makes a retry safe: a request repeating an earlier successful one''s key and content gets that first response again (same status and id, header `Idempotent-Replayed: true`) instead of creating anew. The same key with another request is a 422; a retry while the first runs, a 409. Keys are kept `HP_IDEMPOTENCY_TTL_SECS` (default 24 h).'
        required: false
        schema:
          type: string
          maxLength: 255
          minLength: 1
          pattern: ^[A-Za-z0-9_.:~+/=-]{1,255}$
      requestBody:
        content:
          multipart/form-data:
            schema:
              $ref: '#/components/schemas/MeshUpload'
        required: true
      responses:
        '200':
          description: These bytes were stored already.
          headers:
            Location:
              schema:
                type: string
              description: The new resource.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Mesh'
        '201':
          description: Stored.
          headers:
            Location:
              schema:
                type: string
              description: The new resource.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Mesh'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '408':
          $ref: '#/components/responses/Timeout'
        '409':
          $ref: '#/components/responses/Conflict'
        '413':
          $ref: '#/components/responses/TooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
  /v1/meshes/{id}:
    get:
      summary: The mesh's metadata.
      operationId: getMesh
      parameters:
      - name: id
        in: path
        description: SHA-256 of the OBJ bytes, hex.
        required: true
        schema:
          type: string
      responses:
        '200':
          description: The mesh's metadata.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Mesh'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '408':
          $ref: '#/components/responses/Timeout'
    delete:
      summary: Delete a mesh. Refused (409) while a queued or running job trains on it. Models trained on it keep rendering (each embeds its training mesh); their `mesh_id` then names no stored mesh, until the same OBJ is uploaded again (ids are content hashes).
      operationId: deleteMesh
      parameters:
      - name: id
        in: path
        description: SHA-256 of the OBJ bytes, hex.
        required: true
        schema:
          type: string
      responses:
        '204':
          description: Deleted.
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '408':
          $ref: '#/components/responses/Timeout'
        '409':
          $ref: '#/components/responses/Conflict'
  /v1/training-jobs:
    get:
      summary: 'Training jobs, oldest first (`order=desc`: newest first).'
      operationId: listTrainingJobs
      parameters:
      - name: limit
        in: query
        description: Items per page.
        required: false
        schema:
          type: integer
          format: int64
          default: 20
          maximum: 100
          minimum: 1
      - name: cursor
        in: query
        description: The `next_cursor` of the previous page (of the same `order`).
        required: false
        schema:
          type: string
      - name: order
        in: query
        description: '`asc`: oldest first (the default); `desc`: newest first.'
        required: false
        schema:
          oneOf:
          - $ref: '#/components/schemas/ListOrder'
          default: asc
      - name: status
        in: query
        description: Only jobs with this status.
        required: false
        schema:
          $ref: '#/components/schemas/JobStatus'
      responses:
        '200':
          description: A page of jobs.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Page_TrainingJob'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '408':
          $ref: '#/components/responses/Timeout'
    post:
      summary: Queue a training job. Inputs are checked now (4xx), training happens later.
      operationId: createTrainingJob
      parameters:
      - name: Idempotency-Key
        in: header
        description: 'Makes a retry safe: a request repeating an earlier successful one''s key and content gets that first response again (same status and id, header `Idempotent-Replayed: true`) instead of creating anew. The same key with another request is a 422; a retry while the first runs, a 409. Keys are kept `HP_IDEMPOTENCY_TTL_SECS` (default 24 h).'
        required: false
        schema:
          type: string
          maxLength: 255
          minLength: 1
          pattern: ^[A-Za-z0-9_.:~+/=-]{1,255}$
      requestBody:
        content:
          multipart/form-data:
            schema:
              $ref: '#/components/schemas/TrainingJobForm'
        required: true
      responses:
        '202':
          description: Queued.
          headers:
            Location:
              schema:
                type: string
              description: The new resource.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/TrainingJob'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '408':
          $ref: '#/components/responses/Timeout'
        '409':
          $ref: '#/components/responses/Conflict'
        '413':
          $ref: '#/components/responses/TooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
        '429':
          $ref: '#/components/responses/TooManyRequests'
  /v1/training-jobs/{id}:
    get:
      summary: The job, with its progress while it runs; `wait` long-polls until it ends.
      operationId: getTrainingJob
      parameters:
      - name: id
        in: path
        description: The job's id (a UUID).
        required: true
        schema:
          type: string
      - name: wait
        in: query
        description: |-
          Long-poll: answer as soon as the job has ended (succeeded, failed or cancelled), or
          after this many seconds with its current state, whichever comes first. At most 25
          and under the server's request timeout.
        required: false
        schema:
          type: integer
          format: int64
          default: 0
          maximum: 25
          minimum: 0
      responses:
        '200':
          description: The job, with its progress while it runs.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/TrainingJob'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '408':
          $ref: '#/components/responses/Timeout'
    delete:
      summary: 'Delete an ended job (succeeded, failed or cancelled; its model stays). A queued or running job is not deleted (409): cancel it first, so that a retried cancel never erases history.'
      operationId: deleteTrainingJob
      parameters:
      - name: id
        in: path
        description: The job's id (a UUID).
        required: true
        schema:
          type: string
      responses:
        '204':
          description: Deleted; its model, if any, stays.
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '408':
          $ref: '#/components/responses/Timeout'
        '409':
          $ref: '#/components/responses/Conflict'
  /v1/training-jobs/{id}/cancel:
    post:
      summary: 'Cancel: a queued job is cancelled at once (200); a running one stops within a few seconds (202), whichever replica trains it; an ended one (succeeded, failed, cancelled) is returned as it is (200), so a retried cancel is harmless.'
      operationId: cancelTrainingJob
      parameters:
      - name: id
        in: path
        description: The job's id (a UUID).
        required: true
        schema:
          type: string
      responses:
        '200':
          description: Cancelled, or had ended already (its `status` says how).
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/TrainingJob'
        '202':
          description: Cancellation requested; the job becomes `cancelled` within a few seconds.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/TrainingJob'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '408':
          $ref: '#/components/responses/Timeout'
  /v1/training-jobs/{id}/events:
    get:
      summary: The job's live events (Server-Sent Events), until it ends.
      description: |-
        `event: progress` (with an increasing `id:`; data: one line of `TrainingProgress` JSON)
        at the start and whenever the job's status, stage, progress, iteration or loss changed
        (the store is read every 250 ms); `event: end` (data: the whole `TrainingJob`) once it
        succeeded, failed or was cancelled, and the stream closes; a job already ended gets one
        `progress` and its `end` at once. A comment line every 15 s keeps an idle stream open.
        The stream is bounded: after `HP_MAX_EVENT_STREAM_SECS` (or when the server stops) it sends
        `event: timeout` and closes, and the client reconnects; `event: error` (a problem document)
        if the job is deleted meanwhile. It is not subject to the request timeout.
      operationId: trainingJobEvents
      parameters:
      - name: id
        in: path
        description: The job's id (a UUID).
        required: true
        schema:
          type: string
      responses:
        '200':
          description: 'The event stream: `progress` events (data: `TrainingProgress`), then `end` (data: `TrainingJob`), or `timeout`.'
          content:
            text/event-stream:
              schema:
                type: string
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '408':
          $ref: '#/components/responses/Timeout'
        '429':
          $ref: '#/components/responses/TooManyRequests'
  /v1/training-jobs/{id}/attempts:
    get:
      summary: 'The job''s attempts: every start, the replica that ran it, when, and how it ended. A job whose replica died is taken over by another once the lease expires; its attempt then ends `lease_expired` at the lease''s end, before the next attempt starts.'
      operationId: trainingJobAttempts
      parameters:
      - name: id
        in: path
        description: The job's id (a UUID).
        required: true
        schema:
          type: string
      responses:
        '200':
          description: The attempts, oldest first.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/TrainingJobAttempts'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '408':
          $ref: '#/components/responses/Timeout'
  /v1/models:
    get:
      summary: 'Models, oldest first (`order=desc`: newest first), without their training configuration (the model''s own `GET` has it).'
      operationId: listModels
      parameters:
      - name: limit
        in: query
        description: Items per page.
        required: false
        schema:
          type: integer
          format: int64
          default: 20
          maximum: 100
          minimum: 1
      - name: cursor
        in: query
        description: The `next_cursor` of the previous page (of the same `order`).
        required: false
        schema:
          type: string
      - name: order
        in: query
        description: '`asc`: oldest first (the default); `desc`: newest first.'
        required: false
        schema:
          oneOf:
          - $ref: '#/components/schemas/ListOrder'
          default: asc
      responses:
        '200':
          description: A page of models.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Page_ModelSummary'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '408':
          $ref: '#/components/responses/Timeout'
    post:
      summary: Import a model file (.hpm, as downloaded from /v1/models/{id}/file or written by the CLI's train).
      operationId: importModel
      parameters:
      - name: Idempotency-Key
        in: header
        description: 'Makes a retry safe: a request repeating an earlier successful one''s key and content gets that first response again (same status and id, header `Idempotent-Replayed: true`) instead of creating anew. The same key with another request is a 422; a retry while the first runs, a 409. Keys are kept `HP_IDEMPOTENCY_TTL_SECS` (default 24 h).'
        required: false
        schema:
          type: string
          maxLength: 255
          minLength: 1
          pattern: ^[A-Za-z0-9_.:~+/=-]{1,255}$
      requestBody:
        content:
          multipart/form-data:
            schema:
              $ref: '#/components/schemas/ModelUpload'
        required: true
      responses:
        '201':
          description: Imported under a new id.
          headers:
            Location:
              schema:
                type: string
              description: The new resource.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Model'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '408':
          $ref: '#/components/responses/Timeout'
        '409':
          $ref: '#/components/responses/Conflict'
        '413':
          $ref: '#/components/responses/TooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
        '429':
          $ref: '#/components/responses/TooManyRequests'
  /v1/models/{id}:
    get:
      summary: The model's metadata and metrics.
      operationId: getModel
      parameters:
      - name: id
        in: path
        description: The model's id (a UUID).
        required: true
        schema:
          type: string
      responses:
        '200':
          description: The model's metadata and metrics.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Model'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '408':
          $ref: '#/components/responses/Timeout'
    delete:
      summary: Delete a model.
      operationId: deleteModel
      parameters:
      - name: id
        in: path
        description: The model's id (a UUID).
        required: true
        schema:
          type: string
      responses:
        '204':
          description: Deleted.
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '408':
          $ref: '#/components/responses/Timeout'
    patch:
      summary: Change a model's label (`name`; null removes it); the model as it is now.
      operationId: updateModel
      parameters:
      - name: id
        in: path
        description: The model's id (a UUID).
        required: true
        schema:
          type: string
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/ModelPatch'
        required: true
      responses:
        '200':
          description: The model, changed.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Model'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '408':
          $ref: '#/components/responses/Timeout'
        '413':
          $ref: '#/components/responses/TooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
  /v1/models/{id}/file:
    get:
      summary: The model file (.hpm; weights, metadata and training mesh).
      operationId: downloadModel
      parameters:
      - name: id
        in: path
        description: The model's id (a UUID).
        required: true
        schema:
          type: string
      responses:
        '200':
          description: The file.
          content:
            application/octet-stream:
              schema:
                type: array
                items:
                  type: integer
                  format: int32
                  minimum: 0
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '408':
          $ref: '#/components/responses/Timeout'
  /v1/models/{id}/render:
    get:
      summary: Draw a mesh (default the model's training mesh) with the model's deviation, in its training camera, the object turned by the view offsets.
      operationId: renderModel
      parameters:
      - name: id
        in: path
        description: The model's id (a UUID).
        required: true
        schema:
          type: string
      - name: azimuth_deg
        in: query
        description: Turn the object about its own up axis through its centre (a turntable), degrees.
        required: false
        schema:
          type: number
          format: double
          default: 0
          maximum: 360
          minimum: -360
      - name: elevation_deg
        in: query
        description: Then tip it about the horizontal axis across the line of sight, degrees.
        required: false
        schema:
          type: number
          format: double
          default: 0
          maximum: 360
          minimum: -360
      - name: mesh_id
        in: query
        description: |-
          Draw this uploaded mesh instead of the training mesh (placed where it was, see
          `placement`).
        required: false
        schema:
          type: string
          pattern: ^[0-9a-f]{64}$
      - name: placement
        in: query
        description: |-
          `training` (default): the mesh's normalized frame put where the training mesh's was
          (its bounding-box centre and largest half-extent), turned by `turn_deg`; `file`: the
          file's own coordinates.
        required: false
        schema:
          oneOf:
          - $ref: '#/components/schemas/PlacementName'
          default: training
      - name: turn_deg
        in: query
        description: |-
          With `placement=training`: turn the mesh by `yaw` (about y) or `yaw,pitch` (then
          about x) degrees, for a file that faces another way.
        required: false
        schema:
          type: string
        example: '90'
      - name: layers
        in: query
        description: |-
          Comma-separated subset of `deviated` (black), `analytic` (orange), `sketch` (grey;
          models trained here, training camera only).
        required: false
        schema:
          type: string
          default: deviated
      - name: format
        in: query
        description: svg, json or png.
        required: false
        schema:
          oneOf:
          - $ref: '#/components/schemas/Format'
          default: svg
      - name: scale
        in: query
        description: |-
          With `format=png` (only; a 400 with svg or json): the picture's size relative to the
          camera's image.
        required: false
        schema:
          type: number
          format: double
          default: 1
          maximum: 4
          minimum: 0.25
      - name: If-None-Match
        in: header
        description: ETags of renders the client has (weak ones match too), or `*`.
        required: false
        schema:
          type:
          - string
          - 'null'
      responses:
        '200':
          $ref: '#/components/responses/Rendered'
        '304':
          $ref: '#/components/responses/NotModified'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '408':
          $ref: '#/components/responses/Timeout'
        '422':
          $ref: '#/components/responses/Invalid'
    post:
      summary: Draw with an explicit camera (the object turned by the view offsets in front of it).
      operationId: renderModelWithCamera
      parameters:
      - name: id
        in: path
        description: The model's id (a UUID).
        required: true
        schema:
          type: string
      - name: If-None-Match
        in: header
        description: ETags of renders the client has (weak ones match too), or `*`.
        required: false
        schema:
          type:
          - string
          - 'null'
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/RenderBody'
        required: true
      responses:
        '200':
          $ref: '#/components/responses/Rendered'
        '304':
          $ref: '#/components/responses/NotModified'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '408':
          $ref: '#/components/responses/Timeout'
        '413':
          $ref: '#/components/responses/TooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
  /v1/models/{id}/turntable:
    get:
      summary: 'Several views of one model side by side: the azimuths `azimuth_from_deg` to `azimuth_to_deg` in steps of `azimuth_step_deg` (at most 361), each drawn as the single render draws it (training camera, SVG), in one request: JSON of the views'' SVGs, or (`format=png`) an animated PNG of them.'
      operationId: renderTurntable
      parameters:
      - name: id
        in: path
        description: The model's id (a UUID).
        required: true
        schema:
          type: string
      - name: azimuth_from_deg
        in: query
        description: The first view's turn of the object about its own up axis, degrees.
        required: false
        schema:
          type: number
          format: double
          default: -60
          maximum: 360
          minimum: -360
      - name: azimuth_to_deg
        in: query
        description: |-
          The last view's turn at most (drawn when the steps reach it), degrees; not below
          `azimuth_from_deg`.
        required: false
        schema:
          type: number
          format: double
          default: 60
          maximum: 360
          minimum: -360
      - name: azimuth_step_deg
        in: query
        description: Degrees between views; more than 0, and at most 361 views in all.
        required: false
        schema:
          type: number
          format: double
          default: 15
          exclusiveMinimum: 0
      - name: elevation_deg
        in: query
        description: Every view's tip about the horizontal axis across the line of sight, degrees.
        required: false
        schema:
          type: number
          format: double
          default: 0
          maximum: 360
          minimum: -360
      - name: mesh_id
        in: query
        description: As in the single render.
        required: false
        schema:
          type: string
          pattern: ^[0-9a-f]{64}$
      - name: placement
        in: query
        description: As in the single render.
        required: false
        schema:
          oneOf:
          - $ref: '#/components/schemas/PlacementName'
          default: training
      - name: turn_deg
        in: query
        description: As in the single render.
        required: false
        schema:
          type: string
        example: '90'
      - name: layers
        in: query
        description: As in the single render.
        required: false
        schema:
          type: string
          default: deviated
      - name: format
        in: query
        description: |-
          `json` (every view's SVG, the default) or `png` (an animated PNG, APNG: the views as
          frames, looping; every browser plays it in an `<img>`, other viewers show the first
          frame).
        required: false
        schema:
          oneOf:
          - $ref: '#/components/schemas/TurntableFormat'
          default: json
      - name: scale
        in: query
        description: |-
          With `format=png`: each frame's size relative to the camera's image (all frames
          together at most 2^26 pixels).
        required: false
        schema:
          type: number
          format: double
          default: 1
          maximum: 4
          minimum: 0.25
      - name: frame_ms
        in: query
        description: 'With `format=png`: how long each frame is shown, milliseconds.'
        required: false
        schema:
          type: integer
          format: int32
          default: 100
          maximum: 2000
          minimum: 20
      - name: If-None-Match
        in: header
        description: ETags of turntables the client has (weak ones match too), or `*`.
        required: false
        schema:
          type:
          - string
          - 'null'
      responses:
        '200':
          description: 'The views, in azimuth order: JSON, or an animated PNG (`format=png`).'
          headers:
            Cache-Control:
              schema:
                type: string
              description: How long the client may reuse it.
            ETag:
              schema:
                type: string
              description: Strong validator from the model id and the view parameters.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Turntable'
            image/png:
              schema:
                type: array
                items:
                  type: integer
                  format: int32
                  minimum: 0
        '304':
          $ref: '#/components/responses/NotModified'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '408':
          $ref: '#/components/responses/Timeout'
        '422':
          $ref: '#/components/responses/Invalid'
  /v1/camera-fits:
    post:
      summary: 'Fit the camera that aligns a mesh with a sketch of it: the camera (SPEC §3), its residual (symmetric truncated chamfer / image diagonal), a confidence and up to 3 distinct views that fit nearly as well. Synchronous: a few seconds, bounded by the request timeout.'
      operationId: fitCamera
      requestBody:
        content:
          multipart/form-data:
            schema:
              $ref: '#/components/schemas/CameraFitForm'
        required: true
      responses:
        '200':
          description: The fitted camera.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/CameraFit'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '408':
          $ref: '#/components/responses/Timeout'
        '413':
          $ref: '#/components/responses/TooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
        '429':
          $ref: '#/components/responses/TooManyRequests'
        '503':
          $ref: '#/components/responses/Unavailable'
  /v1/contours:
    post:
      summary: 'The analytic line drawing of a stored mesh in a camera (visible occluding contours, creases and boundaries; no model): SVG, or the SPEC §4 JSON with 3D points.'
      operationId: drawContours
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/ContoursBody'
        required: true
      responses:
        '200':
          description: The drawing.
          content:
            image/svg+xml:
              schema:
                type: string
            application/json:
              schema:
                $ref: '#/components/schemas/ContoursJson'
        '400':
          $ref: '#/components/responses/BadRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '405':
          $ref: '#/components/responses/MethodNotAllowed'
        '408':
          $ref: '#/components/responses/Timeout'
        '413':
          $ref: '#/components/responses/TooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Invalid'
components:
  schemas:
    CameraFit:
      type: object
      description: A fitted camera (`POST /v1/camera-fits`; SPEC §14).
      required:
      - camera
      - residual
      - confidence
      - alternatives
      - seconds
      - warnings
      properties:
        camera:
          type: object
          description: The fitted camera (camera JSON, SPEC §3).
        residual:
          type: number
          format: double
          description: Symmetric truncated chamfer between its contours and the strokes / image diagonal.
        confidence:
          type: number
          format: double
          description: '0–1: high when the residual is low and no distinct view comes close.'
        alternatives:
          type: array
          items:
            $ref: '#/components/schemas/CameraFitAlternative'
          description: Up to 3 distinct views whose residual is within 1.5× the best, best first.
        seconds:
          type: number
          format: double
          description: Wall time of the fit, seconds.
        fov_interval_deg:
          type:
          - array
          - 'null'
          items:
            type: number
            format: double
          description: |-
            The fields of view that fit as well as the fitted one, degrees `[low, high]`
            (perspective fits whose field of view was not given): how well the sketch
            determines the perspective's strength.
        fov_profile:
          type: array
          items:
            type: array
            items:
              type: number
              format: double
          description: The residual along the dolly-zoom family, `[fov_y_deg, residual]` pairs.
        warnings:
          type: array
          items:
            $ref: '#/components/schemas/Warning'
          description: What not to trust blindly about the fit.
    CameraFitAlternative:
      type: object
      description: Another view that fits nearly as well.
      required:
      - camera
      - residual
      properties:
        camera:
          type: object
          description: The camera (camera JSON, SPEC §3).
        residual:
          type: number
          format: double
          description: Its residual.
    CameraFitForm:
      type: object
      description: The form of a camera fit.
      required:
      - sketch
      properties:
        mesh:
          type:
          - string
          - 'null'
          format: binary
          description: OBJ file (or give mesh_id).
        mesh_id:
          type:
          - string
          - 'null'
          description: Id of an uploaded mesh (or give mesh).
        sketch:
          type: string
          format: binary
          description: |-
            SVG, stroke JSON, DifferSketching JSON, or a PNG or JPEG picture of the drawing
            (vectorized; its pixels are the image); told by its content.
        image:
          type:
          - string
          - 'null'
          description: |-
            The sketch's image, `WIDTHxHEIGHT` (default: the size the sketch gives; needed for
            DifferSketching JSON). A sketch of another size is scaled to it.
          example: 1024x1024
        initial_camera:
          type:
          - string
          - 'null'
          description: 'Camera JSON near the right one: the search stays within 35° of it.'
        view_direction:
          type:
          - string
          - 'null'
          description: |-
            Roughly where the eye is, `x,y,z`: the direction from the object towards it (any
            roll); the search stays within 35° of it.
          example: 0.6,0.4,1
        projection:
          type:
          - string
          - 'null'
          description: '`perspective` (default; the field of view is fitted too) or `orthographic`.'
        fov_y_deg:
          type:
          - number
          - 'null'
          format: double
          description: |-
            The vertical field of view in degrees when it is known: fixed instead of fitted (one
            sketch rarely tells it; the answer's `fov_interval_deg` says how well it does).
        seed:
          type:
          - integer
          - 'null'
          format: int64
          description: Seed of the search (the same seed gives the same camera); default 0.
          minimum: 0
    ContourCurve:
      type: object
      description: 'One curve of the analytic drawing: image points and the surface points they depict.'
      required:
      - kind
      - closed
      - points
      - points3d
      properties:
        kind:
          type: string
          description: '`silhouette`, `crease` or `boundary`.'
        closed:
          type: boolean
        points:
          type: array
          items:
            type: array
            items:
              type: number
              format: double
        points3d:
          type: array
          items:
            type: array
            items:
              type: number
              format: double
    ContoursBody:
      type: object
      description: A view of a stored mesh.
      required:
      - mesh_id
      - camera
      properties:
        mesh_id:
          type: string
          description: The mesh's id (uploaded with `POST /v1/meshes`).
          pattern: ^[0-9a-f]{64}$
        camera:
          type: object
          description: Camera JSON (SPEC §3).
        format:
          oneOf:
          - type: 'null'
          - $ref: '#/components/schemas/ContoursFormat'
            description: svg or json.
          default: svg
      additionalProperties: false
    ContoursFormat:
      type: string
      description: What the drawing is written as.
      enum:
      - svg
      - json
    ContoursJson:
      type: object
      description: |-
        The JSON drawing's shape, for the OpenAPI document only (`render::drawing::contours_json`
        writes it).
      required:
      - image
      - sample_spacing_px
      - curves
      properties:
        image:
          type: object
          description: The image's size, pixels.
          required:
          - width
          - height
          properties:
            width:
              type: integer
              format: int32
              minimum: 0
            height:
              type: integer
              format: int32
              minimum: 0
        sample_spacing_px:
          type: number
          format: double
          description: Distance between samples along a curve, pixels.
        curves:
          type: array
          items:
            $ref: '#/components/schemas/ContourCurve'
    Format:
      type: string
      description: What a render is written as.
      enum:
      - svg
      - json
      - png
    JobId:
      type: string
      format: uuid
      description: 'A training job''s id: a random UUID.'
    JobStatus:
      type: string
      description: Where a training job is in its life. Stored as lowercase TEXT, sent as lowercase JSON.
      enum:
      - queued
      - running
      - succeeded
      - failed
      - cancelled
    ListOrder:
      type: string
      description: The order of a list, by when its items were created.
      enum:
      - asc
      - desc
    LossTerms:
      type: object
      description: |-
        The five loss terms of one training iteration, unweighted (`learning::train::LossTerms`;
        their weighted sum is the job's `loss`). A term that is not finite is null.
      required:
      - data
      - shape
      - slope
      - smoothness
      - depth
      properties:
        data:
          type:
          - number
          - 'null'
          format: double
          description: '`L_data`: the deviated drawing''s distance to the matched strokes.'
        shape:
          type:
          - number
          - 'null'
          format: double
          description: '`L_shape`: local shape preservation.'
        slope:
          type:
          - number
          - 'null'
          format: double
          description: '`L_slope`: edges keeping their analytic direction.'
        smoothness:
          type:
          - number
          - 'null'
          format: double
          description: '`L_S`: smoothness of the deviation over the object (0 for the 2D ablation).'
        depth:
          type:
          - number
          - 'null'
          format: double
          description: '`L_depth`: depth order of sample pairs (0 for the 2D ablation).'
    Mesh:
      type: object
      description: A stored mesh (its OBJ bytes are not sent back).
      required:
      - id
      - bytes
      - vertices
      - faces
      - file_name
      - up_axis
      - created_at
      properties:
        id:
          $ref: '#/components/schemas/MeshId'
          description: SHA-256 of the OBJ bytes, hex.
        bytes:
          type: integer
          format: int64
          description: Size of the OBJ file.
        vertices:
          type: integer
          format: int64
          description: Vertices after welding duplicate positions.
        faces:
          type: integer
          format: int64
          description: Triangles after triangulating polygons.
        file_name:
          type:
          - string
          - 'null'
          description: |-
            The file's name as first uploaded (the multipart part's `filename`; the same bytes
            uploaded again keep it); null when none was sent.
          maxLength: 120
        up_axis:
          type: string
          description: |-
            Which way is up in the file (`+y`, `+z`, … or `x,y,z`), given at its first upload:
            views of it turn about this axis, and it is stood upright on a model's.
          example: +y
        created_at:
          $ref: '#/components/schemas/Timestamp'
          description: When it was first uploaded (RFC 3339, UTC).
    MeshId:
      type: string
      description: 'A mesh''s id: the SHA-256 of its OBJ bytes, 64 lowercase hex digits.'
      pattern: ^[0-9a-f]{64}$
    MeshUpload:
      type: object
      description: The upload form.
      required:
      - mesh
      properties:
        mesh:
          type: string
          format: binary
          description: OBJ file; its part's `filename` is kept as the mesh's `file_name`.
          example: |
            v 0 0 0
            v 1 0 0
            v 0 1 0
            f 1 2 3
        up:
          type:
          - string
          - 'null'
          description: |-
            Which way is up in the file: `+y` (default), `+z`, `-z`, … or a vector `x,y,z`.
            Views turn the object about it; it is kept from the first upload (the same bytes
            again with another `up` are a 409).
          example: +z
    Model:
      allOf:
      - $ref: '#/components/schemas/ModelSummary'
        description: Everything a list shows.
      - type: object
        required:
        - config
        properties:
          config:
            type: object
            description: 'The training configuration, every field filled in (only here: lists leave it out).'
      description: |-
        A stored model's metadata and metrics (the file itself: `/v1/models/{id}/file`): a
        list item, [`ModelSummaryView`], and the training configuration.
    ModelId:
      type: string
      format: uuid
      description: 'A model''s id: a random UUID (an imported file gets a new one).'
    ModelPatch:
      type: object
      description: 'A change to a model (JSON merge patch: a field left out stays as it is).'
      properties:
        name:
          type:
          - string
          - 'null'
          description: |-
            The model's label: 1–120 characters after trimming (stored trimmed), no control
            characters; null removes it.
          maxLength: 120
          minLength: 1
      additionalProperties: false
    ModelSummary:
      type: object
      description: |-
        A model as lists show it: its metadata and metrics without the training configuration
        (`GET /v1/models/{id}` has it), which is most of a model's JSON.
      required:
      - id
      - name
      - kind
      - mesh_id
      - up_axis
      - training_camera
      - camera_fit
      - warnings
      - metrics
      - job_id
      - has_sketch
      - bytes
      - created_at
      properties:
        id:
          $ref: '#/components/schemas/ModelId'
          description: The model's id.
        name:
          type:
          - string
          - 'null'
          description: Its label (`PATCH /v1/models/{id}`); null when it has none.
          maxLength: 120
          minLength: 1
        kind:
          type: string
          description: The deviation's architecture (`mlp.kind` of the configuration).
        mesh_id:
          $ref: '#/components/schemas/MeshId'
          description: SHA-256 of the training mesh (its mesh id when uploaded here).
        up_axis:
          type: string
          description: 'The training mesh''s up axis: what views of the model turn the object about.'
          example: +y
        training_camera:
          type: object
          description: The training camera (camera JSON, SPEC §3).
        camera_fit:
          type:
          - object
          - 'null'
          description: |-
            When the training camera was fitted to the sketch (a job without a camera, `train
            --camera auto`): the fit, `{camera, residual, confidence, alternatives, seconds}`;
            null when the camera was given.
        warnings:
          type: array
          items:
            $ref: '#/components/schemas/Warning'
          description: |-
            What not to trust blindly about the model: its fits' warnings, and
            `no_alignment_gain` when it draws the sketch no closer than plain perspective.
        metrics:
          type: object
          description: |-
            SPEC §9 metrics: `training_view` (chamfer_analytic, chamfer_deviated,
            alignment_ratio, smoothness_ratio, ...) and `pairs`.
        job_id:
          oneOf:
          - type: 'null'
          - $ref: '#/components/schemas/JobId'
            description: The job that trained it (null when imported).
        has_sketch:
          type: boolean
          description: |-
            Whether the artist's sketch is stored with it (models trained here), for renders'
            `sketch` layer.
        bytes:
          type: integer
          format: int64
          description: Size of the `.hpm` file.
        created_at:
          $ref: '#/components/schemas/Timestamp'
          description: When it was stored.
    ModelUpload:
      type: object
      description: The import form.
      required:
      - model
      properties:
        model:
          type: string
          format: binary
          description: The model file (.hpm).
    Page_Mesh:
      type: object
      description: A page of a list, oldest first.
      required:
      - items
      - next_cursor
      properties:
        items:
          type: array
          items:
            type: object
            description: A stored mesh (its OBJ bytes are not sent back).
            required:
            - id
            - bytes
            - vertices
            - faces
            - file_name
            - up_axis
            - created_at
            properties:
              id:
                $ref: '#/components/schemas/MeshId'
                description: SHA-256 of the OBJ bytes, hex.
              bytes:
                type: integer
                format: int64
                description: Size of the OBJ file.
              vertices:
                type: integer
                format: int64
                description: Vertices after welding duplicate positions.
              faces:
                type: integer
                format: int64
                description: Triangles after triangulating polygons.
              file_name:
                type:
                - string
                - 'null'
                description: |-
                  The file's name as first uploaded (the multipart part's `filename`; the same bytes
                  uploaded again keep it); null when none was sent.
                maxLength: 120
              up_axis:
                type: string
                description: |-
                  Which way is up in the file (`+y`, `+z`, … or `x,y,z`), given at its first upload:
                  views of it turn about this axis, and it is stood upright on a model's.
                example: +y
              created_at:
                $ref: '#/components/schemas/Timestamp'
                description: When it was first uploaded (RFC 3339, UTC).
          description: At most `limit` resources.
        next_cursor:
          type:
          - string
          - 'null'
          description: Pass as `cursor` for the next page; null on the last page.
    Page_ModelSummary:
      type: object
      description: A page of a list, oldest first.
      required:
      - items
      - next_cursor
      properties:
        items:
          type: array
          items:
            type: object
            description: |-
              A model as lists show it: its metadata and metrics without the training configuration
              (`GET /v1/models/{id}` has it), which is most of a model's JSON.
            required:
            - id
            - name
            - kind
            - mesh_id
            - up_axis
            - training_camera
            - camera_fit
            - warnings
            - metrics
            - job_id
            - has_sketch
            - bytes
            - created_at
            properties:
              id:
                $ref: '#/components/schemas/ModelId'
                description: The model's id.
              name:
                type:
                - string
                - 'null'
                description: Its label (`PATCH /v1/models/{id}`); null when it has none.
                maxLength: 120
                minLength: 1
              kind:
                type: string
                description: The deviation's architecture (`mlp.kind` of the configuration).
              mesh_id:
                $ref: '#/components/schemas/MeshId'
                description: SHA-256 of the training mesh (its mesh id when uploaded here).
              up_axis:
                type: string
                description: 'The training mesh''s up axis: what views of the model turn the object about.'
                example: +y
              training_camera:
                type: object
                description: The training camera (camera JSON, SPEC §3).
              camera_fit:
                type:
                - object
                - 'null'
                description: |-
                  When the training camera was fitted to the sketch (a job without a camera, `train
                  --camera auto`): the fit, `{camera, residual, confidence, alternatives, seconds}`;
                  null when the camera was given.
              warnings:
                type: array
                items:
                  $ref: '#/components/schemas/Warning'
                description: |-
                  What not to trust blindly about the model: its fits' warnings, and
                  `no_alignment_gain` when it draws the sketch no closer than plain perspective.
              metrics:
                type: object
                description: |-
                  SPEC §9 metrics: `training_view` (chamfer_analytic, chamfer_deviated,
                  alignment_ratio, smoothness_ratio, ...) and `pairs`.
              job_id:
                oneOf:
                - type: 'null'
                - $ref: '#/components/schemas/JobId'
                  description: The job that trained it (null when imported).
              has_sketch:
                type: boolean
                description: |-
                  Whether the artist's sketch is stored with it (models trained here), for renders'
                  `sketch` layer.
              bytes:
                type: integer
                format: int64
                description: Size of the `.hpm` file.
              created_at:
                $ref: '#/components/schemas/Timestamp'
                description: When it was stored.
          description: At most `limit` resources.
        next_cursor:
          type:
          - string
          - 'null'
          description: Pass as `cursor` for the next page; null on the last page.
    Page_TrainingJob:
      type: object
      description: A page of a list, oldest first.
      required:
      - items
      - next_cursor
      properties:
        items:
          type: array
          items:
            type: object
            description: A training job and its progress.
            required:
            - id
            - name
            - status
            - mesh_id
            - stage
            - progress
            - loss
            - iteration
            - iterations
            - loss_terms
            - attempts
            - error
            - model_id
            - training_seconds
            - created_at
            - started_at
            - finished_at
            - updated_at
            properties:
              id:
                $ref: '#/components/schemas/JobId'
                description: The job's id.
              name:
                type:
                - string
                - 'null'
                description: |-
                  Its label, given when it was posted (the `name` field); its model takes it. Null
                  when it has none.
                maxLength: 120
                minLength: 1
              status:
                $ref: '#/components/schemas/JobStatus'
                description: Where the job is in its life.
              mesh_id:
                $ref: '#/components/schemas/MeshId'
                description: The mesh it trains on.
              stage:
                type:
                - string
                - 'null'
                description: |-
                  `initial`, `augmentation.rounds[0]`, `augmentation.rounds[1]`, ... (the path of the
                  stage's settings in the configuration); `done` when succeeded.
              progress:
                type: number
                format: double
                description: Fraction of the training's iterations done, 0 to 1.
                maximum: 1
                minimum: 0
              loss:
                type:
                - number
                - 'null'
                format: double
                description: Current total loss.
              iteration:
                type:
                - integer
                - 'null'
                format: int64
                description: |-
                  The current stage's iteration, from 1 (null before the first one and while the
                  camera is fitted).
                minimum: 1
              iterations:
                type:
                - integer
                - 'null'
                format: int64
                description: Iterations the current stage has.
                minimum: 1
              loss_terms:
                oneOf:
                - type: 'null'
                - $ref: '#/components/schemas/LossTerms'
                  description: The unweighted loss terms of that iteration (null before the first one).
              attempts:
                type: integer
                format: int64
                description: Times the job was started (a crash re-queues it).
              error:
                type:
                - string
                - 'null'
                description: Why it failed.
              model_id:
                oneOf:
                - type: 'null'
                - $ref: '#/components/schemas/ModelId'
                  description: The trained model, once succeeded.
              training_seconds:
                type: number
                format: double
                description: Seconds spent training, over all attempts.
              created_at:
                $ref: '#/components/schemas/Timestamp'
                description: When it was queued.
              started_at:
                oneOf:
                - type: 'null'
                - $ref: '#/components/schemas/Timestamp'
                  description: When its last attempt started.
              finished_at:
                oneOf:
                - type: 'null'
                - $ref: '#/components/schemas/Timestamp'
                  description: When it ended.
              updated_at:
                $ref: '#/components/schemas/Timestamp'
                description: When any of its fields last changed.
          description: At most `limit` resources.
        next_cursor:
          type:
          - string
          - 'null'
          description: Pass as `cursor` for the next page; null on the last page.
    PlacementName:
      type: string
      description: |-
        Where a render puts the drawn mesh (`placement`), for the OpenAPI document only:
        `api::Placement::parse` reads the parameter.
      enum:
      - training
      - file
    Problem:
      type: object
      description: 'An RFC 9457 problem document: every error body.'
      required:
      - type
      - title
      - status
      - detail
      properties:
        type:
          type: string
          description: 'Always `about:blank`: the status says what kind of problem it is.'
        title:
          type: string
          description: The status's reason phrase.
        status:
          type: integer
          format: int32
          description: The HTTP status.
          minimum: 0
        detail:
          type: string
          description: What is wrong, precisely (the field, the value, the limit).
    RenderBody:
      type: object
      description: '`POST`''s body: the view parameters and a camera.'
      required:
      - camera
      properties:
        camera:
          type: object
          description: Camera JSON (SPEC §3).
        azimuth_deg:
          type:
          - number
          - 'null'
          format: double
          description: Turn the object about its own up axis through its centre (a turntable), degrees.
          default: 0
          maximum: 360
          minimum: -360
        elevation_deg:
          type:
          - number
          - 'null'
          format: double
          description: Then tip it about the horizontal axis across the line of sight, degrees.
          default: 0
          maximum: 360
          minimum: -360
        mesh_id:
          type:
          - string
          - 'null'
          description: Draw this uploaded mesh instead of the training mesh.
          pattern: ^[0-9a-f]{64}$
        placement:
          oneOf:
          - type: 'null'
          - $ref: '#/components/schemas/PlacementName'
            description: '`training` (default) or `file`, as in the GET.'
          default: training
        turn_deg:
          type:
          - string
          - 'null'
          description: 'With `placement=training`: `yaw` or `yaw,pitch` degrees, as in the GET.'
        layers:
          type:
          - string
          - 'null'
          description: Comma-separated subset of `deviated`, `analytic`, `sketch`.
          default: deviated
        format:
          oneOf:
          - type: 'null'
          - $ref: '#/components/schemas/Format'
            description: svg, json or png.
          default: svg
        scale:
          type:
          - number
          - 'null'
          format: double
          description: |-
            With `format=png` (only; a 400 with svg or json): the picture's size relative to the
            camera's image.
          default: 1
          maximum: 4
          minimum: 0.25
      additionalProperties: false
    RenderCurve:
      type: object
      description: |-
        One curve: deviated image points, the surface points they depict, and their analytic
        projections.
      required:
      - kind
      - closed
      - points
      - points3d
      - analytic_points
      properties:
        kind:
          type: string
          description: '`silhouette`, `crease` or `boundary`.'
        closed:
          type: boolean
        points:
          type: array
          items:
            type: array
            items:
              type: number
              format: double
        points3d:
          type: array
          items:
            type: array
            items:
              type: number
              format: double
        analytic_points:
          type: array
          items:
            type: array
            items:
              type: number
              format: double
    RenderImage:
      type: object
      description: The image's size, pixels.
      required:
      - width
      - height
      properties:
        width:
          type: integer
          format: int32
          minimum: 0
        height:
          type: integer
          format: int32
          minimum: 0
    RenderJson:
      type: object
      description: 'A render as JSON: the SPEC §4 schema plus `analytic_points`.'
      required:
      - image
      - sample_spacing_px
      - curves
      properties:
        image:
          $ref: '#/components/schemas/RenderImage'
        sample_spacing_px:
          type: number
          format: double
          description: Distance between samples along a curve, pixels.
        curves:
          type: array
          items:
            $ref: '#/components/schemas/RenderCurve'
    RenderPng:
      type: string
      format: binary
      description: A PNG picture's bytes.
    StatusView:
      type: object
      description: '`{"status": …}`: liveness and readiness.'
      required:
      - status
      properties:
        status:
          type: string
          description: '`ok` (alive) or `ready`.'
    Timestamp:
      type: string
      format: date-time
      description: |-
        A point in time as the API shows it: RFC 3339 in UTC with milliseconds
        (`2026-12-17T11:44:41.123Z`). SQLite stores that text; PostgreSQL a `timestamptz`, read
        into the same text, so both backends answer alike.
    TrainingJob:
      type: object
      description: A training job and its progress.
      required:
      - id
      - name
      - status
      - mesh_id
      - stage
      - progress
      - loss
      - iteration
      - iterations
      - loss_terms
      - attempts
      - error
      - model_id
      - training_seconds
      - created_at
      - started_at
      - finished_at
      - updated_at
      properties:
        id:
          $ref: '#/components/schemas/JobId'
          description: The job's id.
        name:
          type:
          - string
          - 'null'
          description: |-
            Its label, given when it was posted (the `name` field); its model takes it. Null
            when it has none.
          maxLength: 120
          minLength: 1
        status:
          $ref: '#/components/schemas/JobStatus'
          description: Where the job is in its life.
        mesh_id:
          $ref: '#/components/schemas/MeshId'
          description: The mesh it trains on.
        stage:
          type:
          - string
          - 'null'
          description: |-
            `initial`, `augmentation.rounds[0]`, `augmentation.rounds[1]`, ... (the path of the
            stage's settings in the configuration); `done` when succeeded.
        progress:
          type: number
          format: double
          description: Fraction of the training's iterations done, 0 to 1.
          maximum: 1
          minimum: 0
        loss:
          type:
          - number
          - 'null'
          format: double
          description: Current total loss.
        iteration:
          type:
          - integer
          - 'null'
          format: int64
          description: |-
            The current stage's iteration, from 1 (null before the first one and while the
            camera is fitted).
          minimum: 1
        iterations:
          type:
          - integer
          - 'null'
          format: int64
          description: Iterations the current stage has.
          minimum: 1
        loss_terms:
          oneOf:
          - type: 'null'
          - $ref: '#/components/schemas/LossTerms'
            description: The unweighted loss terms of that iteration (null before the first one).
        attempts:
          type: integer
          format: int64
          description: Times the job was started (a crash re-queues it).
        error:
          type:
          - string
          - 'null'
          description: Why it failed.
        model_id:
          oneOf:
          - type: 'null'
          - $ref: '#/components/schemas/ModelId'
            description: The trained model, once succeeded.
        training_seconds:
          type: number
          format: double
          description: Seconds spent training, over all attempts.
        created_at:
          $ref: '#/components/schemas/Timestamp'
          description: When it was queued.
        started_at:
          oneOf:
          - type: 'null'
          - $ref: '#/components/schemas/Timestamp'
            description: When its last attempt started.
        finished_at:
          oneOf:
          - type: 'null'
          - $ref: '#/components/schemas/Timestamp'
            description: When it ended.
        updated_at:
          $ref: '#/components/schemas/Timestamp'
          description: When any of its fields last changed.
    TrainingJobAttempt:
      type: object
      description: |-
        One start of a training job (`GET /v1/training-jobs/{id}/attempts`): which replica ran
        it, when, and how it ended. Consecutive attempts never overlap: a job is taken over only
        once the previous attempt's lease expired.
      required:
      - attempt
      - replica
      - started_at
      - ended_at
      - outcome
      properties:
        attempt:
          type: integer
          format: int64
          description: |-
            Which start, from 1. Every start counts here, one a shutdown interrupted too (the
            job's `attempts` counts those that used up an attempt).
        replica:
          type: string
          description: |-
            The replica that ran it: `host:pidns:pid:nonce` (its host name, pid namespace, process
            id and a random nonce).
        started_at:
          $ref: '#/components/schemas/Timestamp'
          description: When the replica claimed the job.
        ended_at:
          oneOf:
          - type: 'null'
          - $ref: '#/components/schemas/Timestamp'
            description: When it ended; for a replica that died, when its lease expired. Null while it runs.
        outcome:
          type:
          - string
          - 'null'
          description: |-
            `succeeded`, `failed`, `cancelled`, `requeued` (a shutdown put the job back),
            `lease_lost` (the replica could not renew its lease in time and stopped),
            `lease_expired` (the replica stopped renewing: it died; another took the job over),
            `silent` (the worker process reported no progress for `--worker-silence-secs`, was
            killed, and the job went back to the queue), `storage_full` (trained, but the disk or
            the database had no room for the model: the job went back to the queue). Null while it
            runs.
    TrainingJobAttempts:
      type: object
      description: A training job's attempts, oldest first.
      required:
      - items
      properties:
        items:
          type: array
          items:
            $ref: '#/components/schemas/TrainingJobAttempt'
          description: Every start of the job.
    TrainingJobForm:
      type: object
      description: The form of a new job.
      required:
      - sketch
      properties:
        mesh:
          type:
          - string
          - 'null'
          format: binary
          description: OBJ file (or give mesh_id); its part's `filename` is kept as the mesh's `file_name`.
        mesh_id:
          type:
          - string
          - 'null'
          description: Id of an uploaded mesh (or give mesh).
        sketch:
          type: array
          items:
            type: string
            format: binary
          description: |-
            SVG, stroke JSON, DifferSketching JSON, or a PNG or JPEG picture of the drawing
            (vectorized; its pixels are the image), in the camera's image; told by its content.
            Up to 4 times: sketches of the mesh from different views by the same artist, which
            determine the perspective better than one (the model's training view is the first).
          maxItems: 4
          minItems: 1
        camera:
          type:
          - array
          - 'null'
          items:
            type: string
          description: |-
            Camera JSON (SPEC §3), or `auto` (the default when absent): the worker fits the
            camera to the sketch first (stage `fitting_camera`), as `POST /v1/camera-fits` does.
            With several sketches: once per sketch in the same order, or one `auto` for all; the
            automatic ones are fitted together with one field of view (a given perspective
            camera's when there is one).
        image:
          type:
          - string
          - 'null'
          description: |-
            With an automatic camera: the sketch's image, `WIDTHxHEIGHT` (default: the size
            the sketch gives; needed for DifferSketching JSON).
        projection:
          type:
          - string
          - 'null'
          description: 'With an automatic camera: `perspective` (default) or `orthographic`.'
        fov_y_deg:
          type:
          - number
          - 'null'
          format: double
          description: |-
            With an automatic camera: its vertical field of view in degrees when it is known,
            fixed instead of fitted (one sketch rarely tells it).
        min_fit_confidence:
          type:
          - number
          - 'null'
          format: double
          description: |-
            With an automatic camera: fail the job instead of training when the fit's confidence
            is below this (0–1).
        up:
          type:
          - string
          - 'null'
          description: |-
            With `mesh`: which way is up in the file (`+y` default, `+z`, … or `x,y,z`), as
            `POST /v1/meshes` takes it; the model keeps it. A stored mesh (`mesh_id`) keeps its own.
        config:
          type:
          - string
          - 'null'
          description: Training configuration JSON; every field optional.
        name:
          type:
          - string
          - 'null'
          description: |-
            The job's label, shown in lists (1–120 characters, the rules of a model's name); the
            model it trains takes it.
          maxLength: 120
          minLength: 1
        rescale_sketch:
          type:
          - boolean
          - 'null'
          description: Scale a sketch drawn for another image size.
    TrainingProgress:
      type: object
      description: |-
        A training job's progress: the `data` of its event stream's `progress` events
        (`GET /v1/training-jobs/{id}/events`): the fields of a `TrainingJob` that move while it
        trains.
      required:
      - status
      - stage
      - progress
      - iteration
      - iterations
      - loss
      - loss_terms
      properties:
        status:
          $ref: '#/components/schemas/JobStatus'
          description: Where the job is in its life.
        stage:
          type:
          - string
          - 'null'
          description: The stage (as in the job).
        progress:
          type: number
          format: double
          description: Fraction of the training's iterations done, 0 to 1.
          maximum: 1
          minimum: 0
        iteration:
          type:
          - integer
          - 'null'
          format: int64
          description: The current stage's iteration, from 1.
          minimum: 1
        iterations:
          type:
          - integer
          - 'null'
          format: int64
          description: Iterations the current stage has.
          minimum: 1
        loss:
          type:
          - number
          - 'null'
          format: double
          description: Current total loss.
        loss_terms:
          oneOf:
          - type: 'null'
          - $ref: '#/components/schemas/LossTerms'
            description: The iteration's unweighted loss terms.
    Turntable:
      type: object
      description: 'A turntable (`GET /v1/models/{id}/turntable`): one render per azimuth, in order.'
      required:
      - views
      properties:
        views:
          type: array
          items:
            $ref: '#/components/schemas/TurntableFrame'
          description: The views, in azimuth order.
    TurntableFormat:
      type: string
      description: 'What a turntable is written as: JSON of its views'' SVGs, or an animated PNG of them.'
      enum:
      - json
      - png
    TurntableFrame:
      type: object
      description: One view of a turntable.
      required:
      - azimuth_deg
      - elevation_deg
      - svg
      properties:
        azimuth_deg:
          type: number
          format: double
          description: Its turn of the object about its own up axis, degrees.
        elevation_deg:
          type: number
          format: double
          description: Its tip about the horizontal axis across the line of sight, degrees.
        svg:
          type: string
          description: The drawing, as the single render draws it (`image/svg+xml` text).
    Warning:
      type: object
      description: 'A result delivered with a reservation: a stable code and a sentence.'
      required:
      - code
      - message
      properties:
        code:
          type: string
          description: |-
            `low_fit_confidence`, `fov_at_bound`, `fov_poorly_determined` or
            `no_alignment_gain`.
        message:
          type: string
          description: What it means, for a person.
  responses:
    BadRequest:
      description: Malformed request (a parameter, a missing or unknown field).
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    Conflict:
      description: The resource's state does not allow this.
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    Invalid:
      description: Well-formed but invalid content (mesh, sketch, camera, config, model file).
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    MethodNotAllowed:
      description: The path exists but not with this method.
      headers:
        Allow:
          schema:
            type: string
          description: The methods the path accepts.
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    NotFound:
      description: No such resource (ids that are not ids name nothing).
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    NotModified:
      description: The client's copy (If-None-Match) is current.
      headers:
        Cache-Control:
          schema:
            type: string
          description: How long the client may reuse it.
        ETag:
          schema:
            type: string
          description: Strong validator from the model id and the view parameters.
    Rendered:
      description: The drawing.
      headers:
        Cache-Control:
          schema:
            type: string
          description: How long the client may reuse it.
        ETag:
          schema:
            type: string
          description: Strong validator from the model id and the view parameters.
      content:
        image/svg+xml:
          schema:
            type: string
        application/json:
          schema:
            $ref: '#/components/schemas/RenderJson'
        image/png:
          schema:
            $ref: '#/components/schemas/RenderPng'
    Timeout:
      description: The request took longer than the server's timeout (`HP_REQUEST_TIMEOUT_SECS`).
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    TooLarge:
      description: The body is over the limit.
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    TooManyRequests:
      description: 'Too much work waiting (the job queue is full): repeat the request after `Retry-After`.'
      headers:
        Retry-After:
          schema:
            type: string
          description: Seconds to wait before repeating the request.
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    Unauthorized:
      description: Missing or wrong bearer token.
      headers:
        WWW-Authenticate:
          schema:
            type: string
          description: '`Bearer realm="human-perspective"`, with `error="invalid_token"` when a token was sent and is not the server''s'
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    Unavailable:
      description: 'Not ready: shutting down, or the database does not answer.'
      headers:
        Retry-After:
          schema:
            type: string
          description: Seconds to wait before repeating the request.
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
    UnsupportedMediaType:
      description: The body is not of the expected type.
      content:
        application/problem+json:
          schema:
            $ref: '#/components/schemas/Problem'
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
security:
- {}
- bearer: []
