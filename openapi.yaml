openapi: 3.0.3
info:
  title: human-perspective service
  version: 0.1.0
  description: |
    Learns how an artist's freehand perspective deviates from analytic perspective and
    renders meshes with that deviation (SPEC §11). Every error is an RFC 9457
    `application/problem+json` document with a precise `detail`. When the server has an API
    token (`HP_API_TOKEN`), every `/v1` route requires `Authorization: Bearer <token>`.
servers:
  - url: http://127.0.0.1:8080
security:
  - {}
  - bearer: []
paths:
  /healthz:
    get:
      operationId: healthz
      summary: Liveness (the process answers).
      security: []
      responses:
        "200":
          description: Alive.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Status" }
  /readyz:
    get:
      operationId: readyz
      summary: Readiness (the database answers and the server is not shutting down).
      security: []
      responses:
        "200":
          description: Ready.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Status" }
        "503": { $ref: "#/components/responses/Unavailable" }
  /metrics:
    get:
      operationId: metrics
      summary: Prometheus metrics (request counts and latencies by route, queue depth, jobs by status, training seconds).
      security: []
      responses:
        "200":
          description: Prometheus text exposition format 0.0.4.
          content:
            text/plain:
              schema: { type: string }
  /openapi.yaml:
    get:
      operationId: openapi
      summary: This document.
      security: []
      responses:
        "200":
          description: The OpenAPI description.
          content:
            application/yaml:
              schema: { type: string }

  /v1/meshes:
    get:
      operationId: listMeshes
      summary: Meshes, oldest first.
      parameters:
        - $ref: "#/components/parameters/Limit"
        - $ref: "#/components/parameters/Cursor"
      responses:
        "200":
          description: A page of meshes.
          content:
            application/json:
              schema:
                type: object
                required: [items, next_cursor]
                properties:
                  items: { type: array, items: { $ref: "#/components/schemas/Mesh" } }
                  next_cursor: { $ref: "#/components/schemas/NextCursor" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
    post:
      operationId: createMesh
      summary: Upload a mesh (OBJ). Content-addressed; uploading the same bytes again returns the existing mesh.
      requestBody:
        required: true
        content:
          multipart/form-data:
            schema:
              type: object
              required: [mesh]
              properties:
                mesh: { type: string, format: binary, description: OBJ file., example: "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n" }
      responses:
        "201":
          description: Stored.
          headers:
            Location: { $ref: "#/components/headers/Location" }
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Mesh" }
          links:
            GetMesh: { operationId: getMesh, parameters: { id: "$response.body#/id" } }
            DeleteMesh: { operationId: deleteMesh, parameters: { id: "$response.body#/id" } }
        "200":
          description: These bytes were stored already.
          headers:
            Location: { $ref: "#/components/headers/Location" }
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Mesh" }
          links:
            GetMesh: { operationId: getMesh, parameters: { id: "$response.body#/id" } }
            DeleteMesh: { operationId: deleteMesh, parameters: { id: "$response.body#/id" } }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "413": { $ref: "#/components/responses/TooLarge" }
        "415": { $ref: "#/components/responses/UnsupportedMediaType" }
        "422": { $ref: "#/components/responses/Invalid" }
  /v1/meshes/{id}:
    parameters:
      - $ref: "#/components/parameters/MeshId"
    get:
      operationId: getMesh
      responses:
        "200":
          description: The mesh's metadata.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Mesh" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
    delete:
      operationId: deleteMesh
      summary: Delete a mesh (models keep their own copy of their training mesh).
      responses:
        "204": { description: Deleted. }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "409": { $ref: "#/components/responses/Conflict" }

  /v1/training-jobs:
    get:
      operationId: listTrainingJobs
      summary: Training jobs, oldest first.
      parameters:
        - $ref: "#/components/parameters/Limit"
        - $ref: "#/components/parameters/Cursor"
        - name: status
          in: query
          required: false
          schema: { $ref: "#/components/schemas/JobStatus" }
      responses:
        "200":
          description: A page of jobs.
          content:
            application/json:
              schema:
                type: object
                required: [items, next_cursor]
                properties:
                  items: { type: array, items: { $ref: "#/components/schemas/TrainingJob" } }
                  next_cursor: { $ref: "#/components/schemas/NextCursor" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
    post:
      operationId: createTrainingJob
      summary: Queue a training job. Inputs are checked now (4xx), training happens later.
      requestBody:
        required: true
        content:
          multipart/form-data:
            schema:
              type: object
              required: [sketch, camera]
              properties:
                mesh: { type: string, format: binary, description: OBJ file (or give mesh_id). }
                mesh_id: { type: string, description: Id of an uploaded mesh (or give mesh). }
                sketch: { type: string, format: binary, description: SVG or stroke JSON, in the camera's image. }
                camera: { type: string, description: Camera JSON (SPEC §3). }
                config: { type: string, description: Training configuration JSON; every field optional. }
                rescale_sketch: { type: string, enum: ["true", "false"], description: Scale a sketch drawn for another image size. }
      responses:
        "202":
          description: Queued.
          headers:
            Location: { $ref: "#/components/headers/Location" }
          content:
            application/json:
              schema: { $ref: "#/components/schemas/TrainingJob" }
          links:
            GetTrainingJob: { operationId: getTrainingJob, parameters: { id: "$response.body#/id" } }
            CancelTrainingJob: { operationId: cancelTrainingJob, parameters: { id: "$response.body#/id" } }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "413": { $ref: "#/components/responses/TooLarge" }
        "415": { $ref: "#/components/responses/UnsupportedMediaType" }
        "422": { $ref: "#/components/responses/Invalid" }
  /v1/training-jobs/{id}:
    parameters:
      - $ref: "#/components/parameters/Uuid"
    get:
      operationId: getTrainingJob
      responses:
        "200":
          description: The job, with its progress while it runs.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/TrainingJob" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
    delete:
      operationId: cancelTrainingJob
      summary: Cancel. A queued job is cancelled at once (200); a running one stops at its next iteration (202).
      responses:
        "200":
          description: Cancelled.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/TrainingJob" }
        "202":
          description: Cancellation requested; the job becomes `cancelled` within an iteration.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/TrainingJob" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "409": { $ref: "#/components/responses/Conflict" }

  /v1/models:
    get:
      operationId: listModels
      summary: Models, oldest first.
      parameters:
        - $ref: "#/components/parameters/Limit"
        - $ref: "#/components/parameters/Cursor"
      responses:
        "200":
          description: A page of models.
          content:
            application/json:
              schema:
                type: object
                required: [items, next_cursor]
                properties:
                  items: { type: array, items: { $ref: "#/components/schemas/Model" } }
                  next_cursor: { $ref: "#/components/schemas/NextCursor" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
    post:
      operationId: importModel
      summary: Import a model file (.hpm, as downloaded from /v1/models/{id}/file or written by the CLI's train).
      requestBody:
        required: true
        content:
          multipart/form-data:
            schema:
              type: object
              required: [model]
              properties:
                model: { type: string, format: binary }
      responses:
        "201":
          description: Imported under a new id.
          headers:
            Location: { $ref: "#/components/headers/Location" }
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Model" }
          links:
            GetModel: { operationId: getModel, parameters: { id: "$response.body#/id" } }
            DownloadModel: { operationId: downloadModel, parameters: { id: "$response.body#/id" } }
            RenderModel: { operationId: renderModel, parameters: { id: "$response.body#/id" } }
            DeleteModel: { operationId: deleteModel, parameters: { id: "$response.body#/id" } }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "413": { $ref: "#/components/responses/TooLarge" }
        "415": { $ref: "#/components/responses/UnsupportedMediaType" }
        "422": { $ref: "#/components/responses/Invalid" }
  /v1/models/{id}:
    parameters:
      - $ref: "#/components/parameters/Uuid"
    get:
      operationId: getModel
      responses:
        "200":
          description: The model's metadata and metrics.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Model" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
    delete:
      operationId: deleteModel
      responses:
        "204": { description: Deleted. }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
  /v1/models/{id}/file:
    parameters:
      - $ref: "#/components/parameters/Uuid"
    get:
      operationId: downloadModel
      summary: The model file (.hpm; weights, metadata and training mesh).
      responses:
        "200":
          description: The file.
          content:
            application/octet-stream:
              schema: { type: string, format: binary }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
  /v1/models/{id}/render:
    parameters:
      - $ref: "#/components/parameters/Uuid"
    get:
      operationId: renderModel
      summary: Draw a mesh (default the model's training mesh) with the model's deviation, in its training camera rotated by the offsets.
      parameters:
        - name: azimuth_deg
          in: query
          schema: { type: number, minimum: -360, maximum: 360, default: 0 }
        - name: elevation_deg
          in: query
          schema: { type: number, minimum: -360, maximum: 360, default: 0 }
        - name: mesh_id
          in: query
          schema: { type: string, pattern: "^[0-9a-f]{64}$" }
        - $ref: "#/components/parameters/Layers"
        - $ref: "#/components/parameters/Format"
        - name: If-None-Match
          in: header
          schema: { type: string }
      responses:
        "200": { $ref: "#/components/responses/Render" }
        "304": { $ref: "#/components/responses/NotModified" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "422": { $ref: "#/components/responses/Invalid" }
    post:
      operationId: renderModelWithCamera
      summary: Draw with an explicit camera (offsets relative to it).
      parameters:
        - name: If-None-Match
          in: header
          schema: { type: string }
      requestBody:
        required: true
        content:
          application/json:
            schema:
              type: object
              additionalProperties: false
              required: [camera]
              properties:
                camera: { type: object, description: Camera JSON (SPEC §3). }
                azimuth_deg: { type: number, minimum: -360, maximum: 360, default: 0 }
                elevation_deg: { type: number, minimum: -360, maximum: 360, default: 0 }
                mesh_id: { type: string, pattern: "^[0-9a-f]{64}$" }
                layers: { type: string, default: deviated }
                format: { type: string, enum: [svg, json], default: svg }
      responses:
        "200": { $ref: "#/components/responses/Render" }
        "304": { $ref: "#/components/responses/NotModified" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "413": { $ref: "#/components/responses/TooLarge" }
        "415": { $ref: "#/components/responses/UnsupportedMediaType" }
        "422": { $ref: "#/components/responses/Invalid" }

components:
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
  parameters:
    MeshId:
      name: id
      in: path
      required: true
      description: SHA-256 of the OBJ bytes, hex.
      schema: { type: string }
    Uuid:
      name: id
      in: path
      required: true
      schema: { type: string }
    Limit:
      name: limit
      in: query
      required: false
      schema: { type: integer, minimum: 1, maximum: 100, default: 20 }
    Cursor:
      name: cursor
      in: query
      required: false
      description: The `next_cursor` of the previous page.
      schema: { type: string }
    Layers:
      name: layers
      in: query
      required: false
      description: Comma-separated subset of `deviated` (black), `analytic` (orange), `sketch` (grey; models trained here, training camera only).
      schema: { type: string, default: deviated }
    Format:
      name: format
      in: query
      required: false
      schema: { type: string, enum: [svg, json], default: svg }
  headers:
    Location:
      description: The new resource.
      schema: { type: string }
    ETag:
      description: Strong validator from the model id and the view parameters.
      schema: { type: string }
  responses:
    Render:
      description: The drawing.
      headers:
        ETag: { $ref: "#/components/headers/ETag" }
        Cache-Control:
          schema: { type: string }
      content:
        image/svg+xml:
          schema: { type: string }
        application/json:
          schema: { $ref: "#/components/schemas/RenderJson" }
    NotModified:
      description: The client's copy (If-None-Match) is current.
      headers:
        ETag: { $ref: "#/components/headers/ETag" }
    BadRequest:
      description: Malformed request (a parameter, a missing or unknown field).
      content:
        application/problem+json:
          schema: { $ref: "#/components/schemas/Problem" }
    Unauthorized:
      description: Missing or wrong bearer token.
      headers:
        WWW-Authenticate:
          schema: { type: string }
      content:
        application/problem+json:
          schema: { $ref: "#/components/schemas/Problem" }
    NotFound:
      description: No such resource (ids that are not ids name nothing).
      content:
        application/problem+json:
          schema: { $ref: "#/components/schemas/Problem" }
    Conflict:
      description: The resource's state does not allow this.
      content:
        application/problem+json:
          schema: { $ref: "#/components/schemas/Problem" }
    TooLarge:
      description: The body is over the limit.
      content:
        application/problem+json:
          schema: { $ref: "#/components/schemas/Problem" }
    UnsupportedMediaType:
      description: The body is not of the expected type.
      content:
        application/problem+json:
          schema: { $ref: "#/components/schemas/Problem" }
    Invalid:
      description: Well-formed but invalid content (mesh, sketch, camera, config, model file).
      content:
        application/problem+json:
          schema: { $ref: "#/components/schemas/Problem" }
    Unavailable:
      description: Not ready.
      content:
        application/problem+json:
          schema: { $ref: "#/components/schemas/Problem" }
  schemas:
    Status:
      type: object
      required: [status]
      properties:
        status: { type: string }
    Problem:
      type: object
      required: [type, title, status, detail]
      properties:
        type: { type: string }
        title: { type: string }
        status: { type: integer }
        detail: { type: string }
    NextCursor:
      type: string
      nullable: true
      description: Pass as `cursor` for the next page; null on the last page.
    Mesh:
      type: object
      required: [id, bytes, vertices, faces, created_at]
      properties:
        id: { type: string, pattern: "^[0-9a-f]{64}$" }
        bytes: { type: integer }
        vertices: { type: integer }
        faces: { type: integer }
        created_at: { type: string, format: date-time }
    JobStatus:
      type: string
      enum: [queued, running, succeeded, failed, cancelled]
    TrainingJob:
      type: object
      required: [id, status, mesh_id, stage, progress, loss, attempts, error, model_id, training_seconds, created_at, started_at, finished_at, updated_at]
      properties:
        id: { type: string, format: uuid }
        status: { $ref: "#/components/schemas/JobStatus" }
        mesh_id: { type: string }
        stage:
          type: string
          nullable: true
          description: "`initial`, `augmentation.rounds[0]`, `augmentation.rounds[1]`, ... (the path of the stage's settings in the configuration); `done` when succeeded."
        progress: { type: number, minimum: 0, maximum: 1 }
        loss: { type: number, nullable: true, description: Current total loss. }
        attempts: { type: integer, description: Times the job was started (a crash re-queues it). }
        error: { type: string, nullable: true }
        model_id: { type: string, nullable: true }
        training_seconds: { type: number }
        created_at: { type: string, format: date-time }
        started_at: { type: string, format: date-time, nullable: true }
        finished_at: { type: string, format: date-time, nullable: true }
        updated_at: { type: string, format: date-time }
    Model:
      type: object
      required: [id, kind, mesh_id, training_camera, config, metrics, job_id, has_sketch, bytes, created_at]
      properties:
        id: { type: string, format: uuid }
        kind: { type: string }
        mesh_id: { type: string, description: SHA-256 of the training mesh (its mesh id when uploaded here). }
        training_camera: { type: object }
        config: { type: object }
        metrics: { type: object, description: "SPEC §9 metrics: `training_view` (chamfer_analytic, chamfer_deviated, alignment_ratio, smoothness_ratio, ...) and `pairs`." }
        job_id: { type: string, nullable: true }
        has_sketch: { type: boolean }
        bytes: { type: integer }
        created_at: { type: string, format: date-time }
    RenderJson:
      type: object
      required: [image, sample_spacing_px, curves]
      properties:
        image:
          type: object
          required: [width, height]
          properties:
            width: { type: integer }
            height: { type: integer }
        sample_spacing_px: { type: number }
        curves:
          type: array
          items:
            type: object
            required: [kind, closed, points, points3d, analytic_points]
            properties:
              kind: { type: string }
              closed: { type: boolean }
              points: { type: array, items: { type: array, items: { type: number } } }
              points3d: { type: array, items: { type: array, items: { type: number } } }
              analytic_points: { type: array, items: { type: array, items: { type: number } } }
