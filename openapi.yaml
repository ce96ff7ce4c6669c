openapi: 3.1.0
info:
  title: SFMGNet
  description: Pedestrian trajectory prediction with a physics-informed network (social
    force model with groups). Positions in metres in the client's ground-plane frame,
    time in seconds; horizons of up to 12 steps of 0.4 s with the per-force breakdown.
    Errors are RFC 9457 problem+json.
  version: 0.1.0
paths:
  /v1/sessions/{session_id}/snapshots:
    post:
      tags:
      - sessions
      summary: Send one scene snapshot; get every agent's predicted horizon
      operationId: post_snapshot
      parameters:
      - name: session_id
        in: path
        required: true
        schema:
          type: string
          pattern: ^[A-Za-z0-9._~-]{1,64}$
          description: 1-64 of A-Z a-z 0-9 . _ ~ -
          title: Session Id
        description: 1-64 of A-Z a-z 0-9 . _ ~ -
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/SnapshotRequest'
            examples:
              eth:
                summary: a real ETH scene (frame 4769)
                value:
                  timestamp: 2.8
                  agents:
                  - id: '86'
                    position:
                    - 0.094
                    - 1.176
                  - id: '87'
                    position:
                    - 1.956
                    - 2.796
                  - id: '88'
                    position:
                    - 6.77
                    - 5.722
                  - id: '89'
                    position:
                    - 6.899
                    - 6.466
                  - id: '90'
                    position:
                    - 10.052
                    - 6.211
                  - id: '91'
                    position:
                    - 6.083
                    - 3.757
                  - id: '92'
                    position:
                    - -1.184
                    - 4.969
                  - id: '93'
                    position:
                    - -1.293
                    - 5.577
                  - id: '94'
                    position:
                    - -1.923
                    - 7.048
                  groups:
                  - - '88'
                    - '89'
                  - - '92'
                    - '93'
                  obstacles:
                    segments:
                    - - - -0.793
                        - -0.595
                      - - 14.167
                        - -0.727
                    - - - 14.167
                        - -0.727
                      - - 14.216
                        - 4.893
                    - - - 14.222
                        - 6.359
                      - - 14.098
                        - 13.0
                    - - - 14.58
                        - 12.995
                      - - -0.683
                        - 12.656
                    circles: []
                  horizon_steps: 12
                  frame_id: eth_world
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/PredictionResponse'
        '401':
          description: 'Unauthorized: No valid API key (only when keys are configured)'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                unauthorized:
                  summary: Unauthorized
                  value:
                    type: https://sfmgnet.invalid/problems/unauthorized
                    title: Unauthorized
                    status: 401
                    detail: 'a valid ''Authorization: Bearer <key>'' header is required'
                    instance: /v1/...
        '409':
          description: 'Frame mismatch: The snapshot''s frame_id is not the session''s;
            Stale snapshot: The snapshot''s timestamp is not after the session''s
            last; Destinations changed: The snapshot''s destinations are not the session''s'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                frame-mismatch:
                  summary: Frame mismatch
                  value:
                    type: https://sfmgnet.invalid/problems/frame-mismatch
                    title: Frame mismatch
                    status: 409
                    detail: 'frame_id ''map'': this session is in frame ''eth_world'''
                    instance: /v1/...
                stale-snapshot:
                  summary: Stale snapshot
                  value:
                    type: https://sfmgnet.invalid/problems/stale-snapshot
                    title: Stale snapshot
                    status: 409
                    detail: timestamp 12.0 is not after the session's last 12.4
                    instance: /v1/...
                destinations-changed:
                  summary: Destinations changed
                  value:
                    type: https://sfmgnet.invalid/problems/destinations-changed
                    title: Destinations changed
                    status: 409
                    detail: a session's destinations are fixed by its first snapshot;
                      start a new session
                    instance: /v1/...
        '413':
          description: 'Request too large: Body over the size limit; Over the work
            budget: More engine work than one request may ask for: agents × (1 + modes
            + candidates), summed over the scenes'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                request-too-large:
                  summary: Request too large
                  value:
                    type: https://sfmgnet.invalid/problems/request-too-large
                    title: Request too large
                    status: 413
                    detail: body over the limit of 4194304 bytes
                    instance: /v1/...
                over-work-budget:
                  summary: Over the work budget
                  value:
                    type: https://sfmgnet.invalid/problems/over-work-budget
                    title: Over the work budget
                    status: 413
                    detail: 'scenes: 20480 agent-futures (agents × (1 + modes + candidates)
                      over the scenes), the limit is 8192 (max_request_work)'
                    instance: /v1/...
        '415':
          description: 'Unsupported media type: POST body not declared application/json'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                unsupported-media-type:
                  summary: Unsupported media type
                  value:
                    type: https://sfmgnet.invalid/problems/unsupported-media-type
                    title: Unsupported media type
                    status: 415
                    detail: content-type must be application/json, got text/plain
                    instance: /v1/...
        '422':
          description: 'Invalid request: Invalid input: each field named with the
            reason (malformed JSON: the field ''body''); Over a limit: More of something
            than the service takes (agents, history points, destinations, obstacles):
            the field, the count and the limit (GET /v1/model lists the limits)'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                invalid-request:
                  summary: Invalid request
                  value:
                    type: https://sfmgnet.invalid/problems/invalid-request
                    title: Invalid request
                    status: 422
                    detail: 'agents[0].position: 16.2 m/s since agent ''a'' was last
                      seen, more than 15.0 m/s'
                    instance: /v1/...
                limit-exceeded:
                  summary: Over a limit
                  value:
                    type: https://sfmgnet.invalid/problems/limit-exceeded
                    title: Over a limit
                    status: 422
                    detail: 'agents[0].history: 5000 points, the limit is 1000 (max_history_points)'
                    instance: /v1/...
        '503':
          description: 'Not ready: The model is still loading, or the session store
            does not answer; Session store unavailable: The shared session store did
            not answer; nothing changed; Session busy: Other writers kept changing
            the session'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                not-ready:
                  summary: Not ready
                  value:
                    type: https://sfmgnet.invalid/problems/not-ready
                    title: Not ready
                    status: 503
                    detail: the model is still loading
                    instance: /v1/...
                session-store-unavailable:
                  summary: Session store unavailable
                  value:
                    type: https://sfmgnet.invalid/problems/session-store-unavailable
                    title: Session store unavailable
                    status: 503
                    detail: the shared session store did not answer; nothing was changed,
                      retry later
                    instance: /v1/...
                session-busy:
                  summary: Session busy
                  value:
                    type: https://sfmgnet.invalid/problems/session-busy
                    title: Session busy
                    status: 503
                    detail: session 'lobby' changed under 8 attempts in a row; retry
                    instance: /v1/...
  /v1/sessions/{session_id}:
    get:
      tags:
      - sessions
      summary: Tracks, last timestamp and goal hypotheses
      operationId: get_session
      parameters:
      - name: session_id
        in: path
        required: true
        schema:
          type: string
          pattern: ^[A-Za-z0-9._~-]{1,64}$
          description: 1-64 of A-Z a-z 0-9 . _ ~ -
          title: Session Id
        description: 1-64 of A-Z a-z 0-9 . _ ~ -
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/SessionState'
        '401':
          description: 'Unauthorized: No valid API key (only when keys are configured)'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                unauthorized:
                  summary: Unauthorized
                  value:
                    type: https://sfmgnet.invalid/problems/unauthorized
                    title: Unauthorized
                    status: 401
                    detail: 'a valid ''Authorization: Bearer <key>'' header is required'
                    instance: /v1/...
        '404':
          description: 'Session not found: No such session for this API key (it may
            have expired)'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                session-not-found:
                  summary: Session not found
                  value:
                    type: https://sfmgnet.invalid/problems/session-not-found
                    title: Session not found
                    status: 404
                    detail: no session 'lobby' (it may have expired)
                    instance: /v1/...
        '422':
          description: 'Invalid request: Invalid input: each field named with the
            reason (malformed JSON: the field ''body'')'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                invalid-request:
                  summary: Invalid request
                  value:
                    type: https://sfmgnet.invalid/problems/invalid-request
                    title: Invalid request
                    status: 422
                    detail: 'agents[0].position: 16.2 m/s since agent ''a'' was last
                      seen, more than 15.0 m/s'
                    instance: /v1/...
        '503':
          description: 'Session store unavailable: The shared session store did not
            answer; nothing changed'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                session-store-unavailable:
                  summary: Session store unavailable
                  value:
                    type: https://sfmgnet.invalid/problems/session-store-unavailable
                    title: Session store unavailable
                    status: 503
                    detail: the shared session store did not answer; nothing was changed,
                      retry later
                    instance: /v1/...
    delete:
      tags:
      - sessions
      summary: Forget a session (its event streams end)
      operationId: delete_session
      parameters:
      - name: session_id
        in: path
        required: true
        schema:
          type: string
          pattern: ^[A-Za-z0-9._~-]{1,64}$
          description: 1-64 of A-Z a-z 0-9 . _ ~ -
          title: Session Id
        description: 1-64 of A-Z a-z 0-9 . _ ~ -
      responses:
        '204':
          description: Successful Response
        '401':
          description: 'Unauthorized: No valid API key (only when keys are configured)'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                unauthorized:
                  summary: Unauthorized
                  value:
                    type: https://sfmgnet.invalid/problems/unauthorized
                    title: Unauthorized
                    status: 401
                    detail: 'a valid ''Authorization: Bearer <key>'' header is required'
                    instance: /v1/...
        '404':
          description: 'Session not found: No such session for this API key (it may
            have expired)'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                session-not-found:
                  summary: Session not found
                  value:
                    type: https://sfmgnet.invalid/problems/session-not-found
                    title: Session not found
                    status: 404
                    detail: no session 'lobby' (it may have expired)
                    instance: /v1/...
        '422':
          description: 'Invalid request: Invalid input: each field named with the
            reason (malformed JSON: the field ''body'')'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                invalid-request:
                  summary: Invalid request
                  value:
                    type: https://sfmgnet.invalid/problems/invalid-request
                    title: Invalid request
                    status: 422
                    detail: 'agents[0].position: 16.2 m/s since agent ''a'' was last
                      seen, more than 15.0 m/s'
                    instance: /v1/...
        '503':
          description: 'Session store unavailable: The shared session store did not
            answer; nothing changed'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                session-store-unavailable:
                  summary: Session store unavailable
                  value:
                    type: https://sfmgnet.invalid/problems/session-store-unavailable
                    title: Session store unavailable
                    status: 503
                    detail: the shared session store did not answer; nothing was changed,
                      retry later
                    instance: /v1/...
  /v1/sessions/{session_id}/events:
    get:
      tags:
      - sessions
      summary: The session's snapshots as they are applied (server-sent events, for
        the viewer)
      operationId: session_events
      parameters:
      - name: session_id
        in: path
        required: true
        schema:
          type: string
          pattern: ^[A-Za-z0-9._~-]{1,64}$
          description: 1-64 of A-Z a-z 0-9 . _ ~ -
          title: Session Id
        description: 1-64 of A-Z a-z 0-9 . _ ~ -
      responses:
        '200':
          description: 'first the session''s recent `snapshot` events (up to 60),
            then one per applied snapshot: `observed` positions, `groups`, the session''s
            `obstacles`, `plans` and the `prediction` answered; a `closed` event (`reason`:
            deleted, expired, restarted) ends it'
          content:
            text/event-stream:
              schema:
                type: string
        '401':
          description: 'Unauthorized: No valid API key (only when keys are configured)'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                unauthorized:
                  summary: Unauthorized
                  value:
                    type: https://sfmgnet.invalid/problems/unauthorized
                    title: Unauthorized
                    status: 401
                    detail: 'a valid ''Authorization: Bearer <key>'' header is required'
                    instance: /v1/...
        '404':
          description: 'Session not found: No such session for this API key (it may
            have expired)'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                session-not-found:
                  summary: Session not found
                  value:
                    type: https://sfmgnet.invalid/problems/session-not-found
                    title: Session not found
                    status: 404
                    detail: no session 'lobby' (it may have expired)
                    instance: /v1/...
        '422':
          description: 'Invalid request: Invalid input: each field named with the
            reason (malformed JSON: the field ''body'')'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                invalid-request:
                  summary: Invalid request
                  value:
                    type: https://sfmgnet.invalid/problems/invalid-request
                    title: Invalid request
                    status: 422
                    detail: 'agents[0].position: 16.2 m/s since agent ''a'' was last
                      seen, more than 15.0 m/s'
                    instance: /v1/...
        '429':
          description: 'Too many event streams: This API key has as many event streams
            open as it may'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                too-many-streams:
                  summary: Too many event streams
                  value:
                    type: https://sfmgnet.invalid/problems/too-many-streams
                    title: Too many event streams
                    status: 429
                    detail: this API key already has 16 event streams open (max_event_streams_per_key)
                    instance: /v1/...
        '503':
          description: 'Session store unavailable: The shared session store did not
            answer; nothing changed; Event streams full: The server serves as many
            event streams as it may'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                session-store-unavailable:
                  summary: Session store unavailable
                  value:
                    type: https://sfmgnet.invalid/problems/session-store-unavailable
                    title: Session store unavailable
                    status: 503
                    detail: the shared session store did not answer; nothing was changed,
                      retry later
                    instance: /v1/...
                event-streams-full:
                  summary: Event streams full
                  value:
                    type: https://sfmgnet.invalid/problems/event-streams-full
                    title: Event streams full
                    status: 503
                    detail: the server already serves 256 event streams (max_event_streams)
                    instance: /v1/...
  /v1/predict:
    post:
      tags:
      - prediction
      summary: 'Stateless: each agent brings its own history'
      operationId: predict
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/PredictRequest'
            examples:
              eth:
                summary: a real ETH scene (frame 4769, 9 pedestrians, 2 groups)
                value:
                  timestamp: 2.8
                  agents:
                  - id: '86'
                    history:
                    - - 0.0
                      - 4.514
                      - 2.781
                    - - 0.4
                      - 3.706
                      - 2.697
                    - - 0.8
                      - 3.02
                      - 2.521
                    - - 1.2
                      - 2.37
                      - 2.342
                    - - 1.6
                      - 1.699
                      - 2.023
                    - - 2.0
                      - 1.077
                      - 1.836
                    - - 2.4
                      - 0.533
                      - 1.461
                    - - 2.8
                      - 0.094
                      - 1.176
                  - id: '87'
                    history:
                    - - 0.0
                      - 6.48
                      - 3.707
                    - - 0.4
                      - 5.761
                      - 3.634
                    - - 0.8
                      - 5.197
                      - 3.341
                    - - 1.2
                      - 5.105
                      - 3.342
                    - - 1.6
                      - 3.923
                      - 3.093
                    - - 2.0
                      - 3.25
                      - 3.056
                    - - 2.4
                      - 2.511
                      - 2.928
                    - - 2.8
                      - 1.956
                      - 2.796
                  - id: '88'
                    history:
                    - - 0.0
                      - 2.265
                      - 5.66
                    - - 0.4
                      - 2.958
                      - 5.807
                    - - 0.8
                      - 3.583
                      - 5.823
                    - - 1.2
                      - 4.244
                      - 5.836
                    - - 1.6
                      - 4.892
                      - 5.807
                    - - 2.0
                      - 5.52
                      - 5.651
                    - - 2.4
                      - 6.107
                      - 5.71
                    - - 2.8
                      - 6.77
                      - 5.722
                  - id: '89'
                    history:
                    - - 0.0
                      - 2.378
                      - 6.54
                    - - 0.4
                      - 3.011
                      - 6.55
                    - - 0.8
                      - 3.63
                      - 6.517
                    - - 1.2
                      - 4.289
                      - 6.524
                    - - 1.6
                      - 4.935
                      - 6.489
                    - - 2.0
                      - 5.572
                      - 6.497
                    - - 2.4
                      - 6.286
                      - 6.5
                    - - 2.8
                      - 6.899
                      - 6.466
                  - id: '90'
                    history:
                    - - 0.0
                      - 4.833
                      - 7.772
                    - - 0.4
                      - 5.541
                      - 7.47
                    - - 0.8
                      - 6.284
                      - 7.211
                    - - 1.2
                      - 7.142
                      - 6.949
                    - - 1.6
                      - 7.862
                      - 6.822
                    - - 2.0
                      - 8.565
                      - 6.617
                    - - 2.4
                      - 9.294
                      - 6.373
                    - - 2.8
                      - 10.052
                      - 6.211
                  - id: '91'
                    history:
                    - - 0.0
                      - 10.308
                      - 4.762
                    - - 0.4
                      - 9.699
                      - 4.581
                    - - 0.8
                      - 9.119
                      - 4.395
                    - - 1.2
                      - 8.529
                      - 4.206
                    - - 1.6
                      - 7.889
                      - 4.056
                    - - 2.0
                      - 7.279
                      - 3.903
                    - - 2.4
                      - 6.664
                      - 3.831
                    - - 2.8
                      - 6.083
                      - 3.757
                  - id: '92'
                    history:
                    - - 2.4
                      - -1.883
                      - 5.038
                    - - 2.8
                      - -1.184
                      - 4.969
                  - id: '93'
                    history:
                    - - 2.4
                      - -1.883
                      - 5.647
                    - - 2.8
                      - -1.293
                      - 5.577
                  - id: '94'
                    history:
                    - - 2.4
                      - -2.342
                      - 7.258
                    - - 2.8
                      - -1.923
                      - 7.048
                  groups:
                  - - '88'
                    - '89'
                  - - '92'
                    - '93'
                  obstacles:
                    segments:
                    - - - -0.793
                        - -0.595
                      - - 14.167
                        - -0.727
                    - - - 14.167
                        - -0.727
                      - - 14.216
                        - 4.893
                    - - - 14.222
                        - 6.359
                      - - 14.098
                        - 13.0
                    - - - 14.58
                        - 12.995
                      - - -0.683
                        - 12.656
                    circles: []
                  horizon_steps: 12
                  frame_id: eth_world
        required: true
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/PredictionResponse'
        '401':
          description: 'Unauthorized: No valid API key (only when keys are configured)'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                unauthorized:
                  summary: Unauthorized
                  value:
                    type: https://sfmgnet.invalid/problems/unauthorized
                    title: Unauthorized
                    status: 401
                    detail: 'a valid ''Authorization: Bearer <key>'' header is required'
                    instance: /v1/...
        '413':
          description: 'Request too large: Body over the size limit; Over the work
            budget: More engine work than one request may ask for: agents × (1 + modes
            + candidates), summed over the scenes'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                request-too-large:
                  summary: Request too large
                  value:
                    type: https://sfmgnet.invalid/problems/request-too-large
                    title: Request too large
                    status: 413
                    detail: body over the limit of 4194304 bytes
                    instance: /v1/...
                over-work-budget:
                  summary: Over the work budget
                  value:
                    type: https://sfmgnet.invalid/problems/over-work-budget
                    title: Over the work budget
                    status: 413
                    detail: 'scenes: 20480 agent-futures (agents × (1 + modes + candidates)
                      over the scenes), the limit is 8192 (max_request_work)'
                    instance: /v1/...
        '415':
          description: 'Unsupported media type: POST body not declared application/json'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                unsupported-media-type:
                  summary: Unsupported media type
                  value:
                    type: https://sfmgnet.invalid/problems/unsupported-media-type
                    title: Unsupported media type
                    status: 415
                    detail: content-type must be application/json, got text/plain
                    instance: /v1/...
        '422':
          description: 'Invalid request: Invalid input: each field named with the
            reason (malformed JSON: the field ''body''); Over a limit: More of something
            than the service takes (agents, history points, destinations, obstacles):
            the field, the count and the limit (GET /v1/model lists the limits)'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                invalid-request:
                  summary: Invalid request
                  value:
                    type: https://sfmgnet.invalid/problems/invalid-request
                    title: Invalid request
                    status: 422
                    detail: 'agents[0].position: 16.2 m/s since agent ''a'' was last
                      seen, more than 15.0 m/s'
                    instance: /v1/...
                limit-exceeded:
                  summary: Over a limit
                  value:
                    type: https://sfmgnet.invalid/problems/limit-exceeded
                    title: Over a limit
                    status: 422
                    detail: 'agents[0].history: 5000 points, the limit is 1000 (max_history_points)'
                    instance: /v1/...
        '503':
          description: 'Not ready: The model is still loading, or the session store
            does not answer'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                not-ready:
                  summary: Not ready
                  value:
                    type: https://sfmgnet.invalid/problems/not-ready
                    title: Not ready
                    status: 503
                    detail: the model is still loading
                    instance: /v1/...
  /v1/batch:
    post:
      tags:
      - prediction
      summary: Score many scenes
      operationId: batch
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/BatchRequest'
        required: true
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/BatchResponse'
        '401':
          description: 'Unauthorized: No valid API key (only when keys are configured)'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                unauthorized:
                  summary: Unauthorized
                  value:
                    type: https://sfmgnet.invalid/problems/unauthorized
                    title: Unauthorized
                    status: 401
                    detail: 'a valid ''Authorization: Bearer <key>'' header is required'
                    instance: /v1/...
        '413':
          description: 'Request too large: Body over the size limit; Over the work
            budget: More engine work than one request may ask for: agents × (1 + modes
            + candidates), summed over the scenes'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                request-too-large:
                  summary: Request too large
                  value:
                    type: https://sfmgnet.invalid/problems/request-too-large
                    title: Request too large
                    status: 413
                    detail: body over the limit of 4194304 bytes
                    instance: /v1/...
                over-work-budget:
                  summary: Over the work budget
                  value:
                    type: https://sfmgnet.invalid/problems/over-work-budget
                    title: Over the work budget
                    status: 413
                    detail: 'scenes: 20480 agent-futures (agents × (1 + modes + candidates)
                      over the scenes), the limit is 8192 (max_request_work)'
                    instance: /v1/...
        '415':
          description: 'Unsupported media type: POST body not declared application/json'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                unsupported-media-type:
                  summary: Unsupported media type
                  value:
                    type: https://sfmgnet.invalid/problems/unsupported-media-type
                    title: Unsupported media type
                    status: 415
                    detail: content-type must be application/json, got text/plain
                    instance: /v1/...
        '422':
          description: 'Invalid request: Invalid input: each field named with the
            reason (malformed JSON: the field ''body''); Over a limit: More of something
            than the service takes (agents, history points, destinations, obstacles):
            the field, the count and the limit (GET /v1/model lists the limits)'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                invalid-request:
                  summary: Invalid request
                  value:
                    type: https://sfmgnet.invalid/problems/invalid-request
                    title: Invalid request
                    status: 422
                    detail: 'agents[0].position: 16.2 m/s since agent ''a'' was last
                      seen, more than 15.0 m/s'
                    instance: /v1/...
                limit-exceeded:
                  summary: Over a limit
                  value:
                    type: https://sfmgnet.invalid/problems/limit-exceeded
                    title: Over a limit
                    status: 422
                    detail: 'agents[0].history: 5000 points, the limit is 1000 (max_history_points)'
                    instance: /v1/...
        '503':
          description: 'Not ready: The model is still loading, or the session store
            does not answer'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                not-ready:
                  summary: Not ready
                  value:
                    type: https://sfmgnet.invalid/problems/not-ready
                    title: Not ready
                    status: 503
                    detail: the model is still loading
                    instance: /v1/...
  /v1/model:
    get:
      tags:
      - model
      summary: The model card, what this process loaded and its limits
      operationId: get_model
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                additionalProperties: true
                type: object
                title: Response Get Model
        '401':
          description: 'Unauthorized: No valid API key (only when keys are configured)'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                unauthorized:
                  summary: Unauthorized
                  value:
                    type: https://sfmgnet.invalid/problems/unauthorized
                    title: Unauthorized
                    status: 401
                    detail: 'a valid ''Authorization: Bearer <key>'' header is required'
                    instance: /v1/...
        '503':
          description: 'Not ready: The model is still loading, or the session store
            does not answer'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                not-ready:
                  summary: Not ready
                  value:
                    type: https://sfmgnet.invalid/problems/not-ready
                    title: Not ready
                    status: 503
                    detail: the model is still loading
                    instance: /v1/...
  /healthz:
    get:
      tags:
      - operations
      summary: The process is up (liveness)
      operationId: healthz
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                additionalProperties:
                  type: string
                type: object
                title: Response Healthz
  /readyz:
    get:
      tags:
      - operations
      summary: The model is loaded and warmed up and the session store answers
      operationId: readyz
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema: {}
        '503':
          description: 'Not ready: The model is still loading, or the session store
            does not answer'
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/ProblemDetails'
              examples:
                not-ready:
                  summary: Not ready
                  value:
                    type: https://sfmgnet.invalid/problems/not-ready
                    title: Not ready
                    status: 503
                    detail: the model is still loading
                    instance: /v1/...
  /metrics:
    get:
      tags:
      - operations
      summary: Prometheus metrics
      operationId: metrics
      responses:
        '200':
          description: Successful Response
          content:
            text/plain:
              schema:
                type: string
components:
  schemas:
    AgentPrediction:
      properties:
        id:
          type: string
          title: Id
        status:
          type: string
          enum:
          - predicted
          - warming_up
          - planned
          title: Status
          description: 'planned: the agent follows its plan (`trajectory` is the plan;
            no forces)'
        needs:
          anyOf:
          - type: string
          - type: 'null'
          title: Needs
          description: what a warming-up agent still needs
        trajectory:
          anyOf:
          - items:
              prefixItems:
              - type: number
                maximum: 1000000.0
                minimum: -1000000.0
              - type: number
                maximum: 1000000.0
                minimum: -1000000.0
              type: array
              maxItems: 2
              minItems: 2
            type: array
          - type: 'null'
          title: Trajectory
        covariance:
          anyOf:
          - items:
              prefixItems:
              - type: number
              - type: number
              - type: number
              type: array
              maxItems: 3
              minItems: 3
            type: array
          - type: 'null'
          title: Covariance
          description: '[m²] per predicted position, its 2×2 covariance as [σxx, σxy,
            σyy] (a Gaussian about the position: the 50 % ellipse is where (p − x)ᵀ
            Σ⁻¹ (p − x) ≤ 1.386, the 90 % one ≤ 4.605), fitted on the model''s training
            scenes (the model card''s `spread`); null when the model states none'
        forces:
          anyOf:
          - additionalProperties:
              items:
                prefixItems:
                - type: number
                  maximum: 1000000.0
                  minimum: -1000000.0
                - type: number
                  maximum: 1000000.0
                  minimum: -1000000.0
                type: array
                maxItems: 2
                minItems: 2
              type: array
            type: object
          - type: 'null'
          title: Forces
          description: '[m/s²] per predicted step, the accelerations at its start:
            goal, obstacle, pedestrian, group, total. With the default real-data model
            the four forces are each one''s contribution to the total and add up to
            it exactly (total = goal + obstacle + pedestrian + group); with the paper''s
            synthetic-trained model (card architecture ''synthetic'') the total is
            the recombination of the four (the paper''s Eq. 15), not their sum.'
        goal:
          anyOf:
          - $ref: '#/components/schemas/GoalOut'
          - type: 'null'
        modes:
          anyOf:
          - items:
              $ref: '#/components/schemas/ModeOut'
            type: array
          - type: 'null'
          title: Modes
          description: the M most probable futures, most probable first (request `modes`
            > 1)
        mode_remainder:
          anyOf:
          - type: number
          - type: 'null'
          title: Mode Remainder
          description: probability of the futures not in `modes`
        ade_m:
          anyOf:
          - type: number
          - type: 'null'
          title: Ade M
        fde_m:
          anyOf:
          - type: number
          - type: 'null'
          title: Fde M
        min_ade_m:
          anyOf:
          - type: number
          - type: 'null'
          title: Min Ade M
          description: '/v1/batch with a future and `modes` > 1: the smallest ADE
            over the modes'
        min_fde_m:
          anyOf:
          - type: number
          - type: 'null'
          title: Min Fde M
          description: '... and the smallest FDE'
      type: object
      required:
      - id
      - status
      title: AgentPrediction
    BatchMetrics:
      properties:
        ade:
          anyOf:
          - type: number
          - type: 'null'
          title: Ade
        fde:
          anyOf:
          - type: number
          - type: 'null'
          title: Fde
        agents:
          type: integer
          title: Agents
        min_ade:
          anyOf:
          - type: number
          - type: 'null'
          title: Min Ade
        min_fde:
          anyOf:
          - type: number
          - type: 'null'
          title: Min Fde
      type: object
      required:
      - ade
      - fde
      - agents
      title: BatchMetrics
      description: 'Means over the agents with a future (min_*: over the scenes with
        ``modes`` > 1).'
    BatchRequest:
      properties:
        scenes:
          items:
            $ref: '#/components/schemas/BatchScene'
          type: array
          minItems: 1
          title: Scenes
      additionalProperties: false
      type: object
      required:
      - scenes
      title: BatchRequest
    BatchResponse:
      properties:
        results:
          items:
            $ref: '#/components/schemas/PredictionResponse'
          type: array
          title: Results
        metrics:
          $ref: '#/components/schemas/BatchMetrics'
        scene_metrics:
          items:
            $ref: '#/components/schemas/BatchMetrics'
          type: array
          title: Scene Metrics
          description: the same means for each scene, in order
      type: object
      required:
      - results
      - metrics
      title: BatchResponse
    BatchScene:
      properties:
        groups:
          items:
            items:
              type: string
              maxLength: 64
              minLength: 1
            type: array
          type: array
          title: Groups
          description: agents walking together, by id
        obstacles:
          anyOf:
          - $ref: '#/components/schemas/ObstaclesIn'
          - type: 'null'
        destinations:
          items:
            prefixItems:
            - type: number
              maximum: 1000000.0
              minimum: -1000000.0
            - type: number
              maximum: 1000000.0
              minimum: -1000000.0
            type: array
            maxItems: 2
            minItems: 2
          type: array
          title: Destinations
          description: known destinations (extra goal hypotheses)
        horizon_steps:
          type: integer
          maximum: 12.0
          minimum: 1.0
          title: Horizon Steps
          default: 12
        modules:
          items:
            type: string
            enum:
            - goal
            - obstacle
            - pedestrian
            - group
          type: array
          title: Modules
        modes:
          type: integer
          maximum: 9.0
          minimum: 1.0
          title: Modes
          description: 'futures per predicted agent. 1: the single future (`trajectory`).
            M > 1: also `modes`, the M most probable futures, most probable first,
            each with its probability, and `mode_remainder`, the probability of the
            futures not returned. A person''s candidate futures are the single future''s
            goal and the IMM''s goal hypotheses, their probabilities calibrated on
            the model''s training scenes (the card''s `mode_calibration`). Mode m
            rolls out every person of the scene toward their own m-th mode, all M
            in one engine call: each person''s probabilities are their own, not a
            joint distribution over people.'
          default: 1
        frame_id:
          anyOf:
          - type: string
            maxLength: 128
          - type: 'null'
          title: Frame Id
        plans:
          items:
            $ref: '#/components/schemas/PlanIn'
          type: array
          title: Plans
          description: 'agents whose future is known (the robot''s own plan): they
            move along it, everyone else reacts to them through the same pedestrian
            force, and they need no history beyond their position now'
        candidates:
          items:
            $ref: '#/components/schemas/CandidateIn'
          type: array
          maxItems: 16
          title: Candidates
          description: 'alternative plans for the same scene, answered in the same
            engine call: each with everyone''s predicted futures under it and how
            close it comes to them'
        clearance_m:
          type: number
          maximum: 100.0
          exclusiveMinimum: 0.0
          title: Clearance M
          description: '[m] a candidate''s `first_step_within_clearance` is the first
            step some predicted person is closer than this'
          default: 0.5
        timestamp:
          anyOf:
          - type: number
          - type: 'null'
          title: Timestamp
          description: '[s]; default the latest history time'
        agents:
          items:
            $ref: '#/components/schemas/HistoryAgent'
          type: array
          minItems: 1
          title: Agents
        future:
          anyOf:
          - additionalProperties:
              items:
                prefixItems:
                - type: number
                  maximum: 1000000.0
                  minimum: -1000000.0
                - type: number
                  maximum: 1000000.0
                  minimum: -1000000.0
                type: array
                maxItems: 2
                minItems: 2
              type: array
            type: object
          - type: 'null'
          title: Future
          description: true future positions by id, one per 0.4 s step
      additionalProperties: false
      type: object
      required:
      - agents
      title: BatchScene
    CandidateIn:
      properties:
        plans:
          items:
            $ref: '#/components/schemas/PlanIn'
          type: array
          minItems: 1
          title: Plans
      additionalProperties: false
      type: object
      required:
      - plans
      title: CandidateIn
      description: 'One alternative the caller weighs: these plans (on top of the
        request''s `plans`, a

        candidate''s plan of the same id replacing it).'
    CandidateOut:
      properties:
        agents:
          items:
            $ref: '#/components/schemas/AgentPrediction'
          type: array
          title: Agents
          description: 'each agent''s `trajectory` under this plan (forces and goals:
            the request''s own answer)'
        min_distance_m:
          anyOf:
          - type: number
          - type: 'null'
          title: Min Distance M
          description: 'smallest predicted distance between a planned agent and any
            person over the horizon [m] (null: nobody predicted)'
        closest_agent:
          anyOf:
          - type: string
          - type: 'null'
          title: Closest Agent
          description: the person at that distance
        closest_step:
          anyOf:
          - type: integer
          - type: 'null'
          title: Closest Step
          description: its horizon step, 0-based
        first_step_within_clearance:
          anyOf:
          - type: integer
          - type: 'null'
          title: First Step Within Clearance
          description: 'first step (0-based) with a person closer than `clearance_m`;
            null: none'
      type: object
      required:
      - agents
      - min_distance_m
      - closest_agent
      - closest_step
      - first_step_within_clearance
      title: CandidateOut
      description: Everyone's predicted futures under one candidate plan, and how
        close it comes.
    Circle:
      properties:
        center:
          prefixItems:
          - type: number
            maximum: 1000000.0
            minimum: -1000000.0
          - type: number
            maximum: 1000000.0
            minimum: -1000000.0
          type: array
          maxItems: 2
          minItems: 2
          title: Center
        radius:
          type: number
          exclusiveMinimum: 0.0
          title: Radius
          description: '[m], > 0'
      additionalProperties: false
      type: object
      required:
      - center
      - radius
      title: Circle
    GoalOut:
      properties:
        position:
          prefixItems:
          - type: number
          - type: number
          type: array
          maxItems: 2
          minItems: 2
          title: Position
          description: '[m] the most probable goal hypothesis: where a constant-turn-rate
            arc of 8 m from the track''s estimate ends, or one of the scene''s destinations.
            A look-ahead point, not a destination: an arc''s end is pushed back out
            to 8 m once the walker comes within 4 m of it.'
        direction:
          prefixItems:
          - type: number
          - type: number
          type: array
          maxItems: 2
          minItems: 2
          title: Direction
          description: e_α, the unit mixture Σ μ_k e_k of the directions to every
            hypothesis
        probability:
          type: number
          title: Probability
          description: the IMM probability μ of that hypothesis
      type: object
      required:
      - position
      - direction
      - probability
      title: GoalOut
      description: 'The session''s IMM goal estimate of one track (``GET /v1/sessions/{id}``
        has all its

        hypotheses).'
    HistoryAgent:
      properties:
        id:
          type: string
          maxLength: 64
          minLength: 1
          title: Id
        history:
          items:
            prefixItems:
            - type: number
            - type: number
              maximum: 1000000.0
              minimum: -1000000.0
            - type: number
              maximum: 1000000.0
              minimum: -1000000.0
            type: array
            maxItems: 3
            minItems: 3
          type: array
          minItems: 1
          title: History
          description: '[[t, x, y], ...], t [s] increasing, positions [m]. Of a longer
            history the most recent 72 points are used (as many as a session keeps
            of a track: 3.6 s at 20 Hz); more than the service''s max_history_points
            (GET /v1/model) is refused'
      additionalProperties: false
      type: object
      required:
      - id
      - history
      title: HistoryAgent
    ModeOut:
      properties:
        probability:
          type: number
          title: Probability
          description: probability of this future; with the agent's other modes and
            `mode_remainder` they sum to 1
        trajectory:
          items:
            prefixItems:
            - type: number
              maximum: 1000000.0
              minimum: -1000000.0
            - type: number
              maximum: 1000000.0
              minimum: -1000000.0
            type: array
            maxItems: 2
            minItems: 2
          type: array
          title: Trajectory
        covariance:
          anyOf:
          - items:
              prefixItems:
              - type: number
              - type: number
              - type: number
              type: array
              maxItems: 3
              minItems: 3
            type: array
          - type: 'null'
          title: Covariance
          description: '[m²] per predicted position, its 2×2 covariance as [σxx, σxy,
            σyy] (a Gaussian about the position: the 50 % ellipse is where (p − x)ᵀ
            Σ⁻¹ (p − x) ≤ 1.386, the 90 % one ≤ 4.605), fitted on the model''s training
            scenes (the model card''s `spread`); null when the model states none'
        forces:
          additionalProperties:
            items:
              prefixItems:
              - type: number
                maximum: 1000000.0
                minimum: -1000000.0
              - type: number
                maximum: 1000000.0
                minimum: -1000000.0
              type: array
              maxItems: 2
              minItems: 2
            type: array
          type: object
          title: Forces
          description: '[m/s²] as the agent''s `forces`'
      type: object
      required:
      - probability
      - trajectory
      - forces
      title: ModeOut
      description: One of an agent's futures (``modes`` > 1).
    ModelInfo:
      properties:
        name:
          type: string
          title: Name
        version:
          type: string
          title: Version
        sha256:
          type: string
          title: Sha256
      type: object
      required:
      - name
      - version
      - sha256
      title: ModelInfo
    NoiseBinOut:
      properties:
        start_s:
          type: number
          title: Start S
          description: when the bin starts [s]
        lag0_m2:
          type: number
          title: Lag0 M2
          description: Σ|Δd_k|² over the snapshot's 2.8 s tracks [m²]
        lag1_m2:
          type: number
          title: Lag1 M2
          description: Σ Δd_k·Δd_(k+1) over the same [m²]
      type: object
      required:
      - start_s
      - lag0_m2
      - lag1_m2
      title: NoiseBinOut
      description: 'One 0.4 s bin of the session''s noise history: the second-difference
        sums of the first

        snapshot in it that was predicted.'
    ObstaclesIn:
      properties:
        segments:
          items:
            prefixItems:
            - prefixItems:
              - type: number
                maximum: 1000000.0
                minimum: -1000000.0
              - type: number
                maximum: 1000000.0
                minimum: -1000000.0
              type: array
              maxItems: 2
              minItems: 2
            - prefixItems:
              - type: number
                maximum: 1000000.0
                minimum: -1000000.0
              - type: number
                maximum: 1000000.0
                minimum: -1000000.0
              type: array
              maxItems: 2
              minItems: 2
            type: array
            maxItems: 2
            minItems: 2
          type: array
          title: Segments
          description: wall segments, two end points each [m]
        circles:
          items:
            $ref: '#/components/schemas/Circle'
          type: array
          title: Circles
      additionalProperties: false
      type: object
      title: ObstaclesIn
    PlanIn:
      properties:
        id:
          type: string
          maxLength: 64
          minLength: 1
          title: Id
          description: an agent of the request (the robot, or any agent the caller
            controls)
        trajectory:
          items:
            prefixItems:
            - type: number
              maximum: 1000000.0
              minimum: -1000000.0
            - type: number
              maximum: 1000000.0
              minimum: -1000000.0
            type: array
            maxItems: 2
            minItems: 2
          type: array
          maxItems: 12
          minItems: 1
          title: Trajectory
          description: its positions every 0.4 s from now on [m], exactly `horizon_steps`
            of them, none faster than 15 m/s from the one before (the first from the
            agent's position now)
      additionalProperties: false
      type: object
      required:
      - id
      - trajectory
      title: PlanIn
      description: 'A known future: the agent moves along it instead of being predicted.'
    PredictRequest:
      properties:
        groups:
          items:
            items:
              type: string
              maxLength: 64
              minLength: 1
            type: array
          type: array
          title: Groups
          description: agents walking together, by id
        obstacles:
          anyOf:
          - $ref: '#/components/schemas/ObstaclesIn'
          - type: 'null'
        destinations:
          items:
            prefixItems:
            - type: number
              maximum: 1000000.0
              minimum: -1000000.0
            - type: number
              maximum: 1000000.0
              minimum: -1000000.0
            type: array
            maxItems: 2
            minItems: 2
          type: array
          title: Destinations
          description: known destinations (extra goal hypotheses)
        horizon_steps:
          type: integer
          maximum: 12.0
          minimum: 1.0
          title: Horizon Steps
          default: 12
        modules:
          items:
            type: string
            enum:
            - goal
            - obstacle
            - pedestrian
            - group
          type: array
          title: Modules
        modes:
          type: integer
          maximum: 9.0
          minimum: 1.0
          title: Modes
          description: 'futures per predicted agent. 1: the single future (`trajectory`).
            M > 1: also `modes`, the M most probable futures, most probable first,
            each with its probability, and `mode_remainder`, the probability of the
            futures not returned. A person''s candidate futures are the single future''s
            goal and the IMM''s goal hypotheses, their probabilities calibrated on
            the model''s training scenes (the card''s `mode_calibration`). Mode m
            rolls out every person of the scene toward their own m-th mode, all M
            in one engine call: each person''s probabilities are their own, not a
            joint distribution over people.'
          default: 1
        frame_id:
          anyOf:
          - type: string
            maxLength: 128
          - type: 'null'
          title: Frame Id
        plans:
          items:
            $ref: '#/components/schemas/PlanIn'
          type: array
          title: Plans
          description: 'agents whose future is known (the robot''s own plan): they
            move along it, everyone else reacts to them through the same pedestrian
            force, and they need no history beyond their position now'
        candidates:
          items:
            $ref: '#/components/schemas/CandidateIn'
          type: array
          maxItems: 16
          title: Candidates
          description: 'alternative plans for the same scene, answered in the same
            engine call: each with everyone''s predicted futures under it and how
            close it comes to them'
        clearance_m:
          type: number
          maximum: 100.0
          exclusiveMinimum: 0.0
          title: Clearance M
          description: '[m] a candidate''s `first_step_within_clearance` is the first
            step some predicted person is closer than this'
          default: 0.5
        timestamp:
          anyOf:
          - type: number
          - type: 'null'
          title: Timestamp
          description: '[s]; default the latest history time'
        agents:
          items:
            $ref: '#/components/schemas/HistoryAgent'
          type: array
          minItems: 1
          title: Agents
      additionalProperties: false
      type: object
      required:
      - agents
      title: PredictRequest
    PredictionResponse:
      properties:
        session_id:
          anyOf:
          - type: string
          - type: 'null'
          title: Session Id
        timestamp:
          type: number
          title: Timestamp
        step_s:
          type: number
          title: Step S
        frame_id:
          anyOf:
          - type: string
          - type: 'null'
          title: Frame Id
        model:
          $ref: '#/components/schemas/ModelInfo'
        agents:
          items:
            $ref: '#/components/schemas/AgentPrediction'
          type: array
          title: Agents
        candidates:
          anyOf:
          - items:
              $ref: '#/components/schemas/CandidateOut'
            type: array
          - type: 'null'
          title: Candidates
          description: one per request candidate, in order
        velocity_noise:
          anyOf:
          - $ref: '#/components/schemas/VelocityNoiseOut'
          - type: 'null'
          description: the velocity estimate's noise statistic; null where nothing
            was predicted
      type: object
      required:
      - timestamp
      - step_s
      - model
      - agents
      title: PredictionResponse
    SessionState:
      properties:
        session_id:
          type: string
          title: Session Id
        frame_id:
          anyOf:
          - type: string
          - type: 'null'
          title: Frame Id
        last_timestamp:
          anyOf:
          - type: number
          - type: 'null'
          title: Last Timestamp
        snapshots:
          type: integer
          title: Snapshots
        tracks:
          items:
            $ref: '#/components/schemas/TrackState'
          type: array
          title: Tracks
        noise_history:
          items:
            $ref: '#/components/schemas/NoiseBinOut'
          type: array
          title: Noise History
          description: what the session pools into the velocity filter's noise statistic
            (the last 30 s), oldest first
      type: object
      required:
      - session_id
      - frame_id
      - last_timestamp
      - snapshots
      - tracks
      title: SessionState
    SnapshotAgent:
      properties:
        id:
          type: string
          maxLength: 64
          minLength: 1
          title: Id
        position:
          prefixItems:
          - type: number
            maximum: 1000000.0
            minimum: -1000000.0
          - type: number
            maximum: 1000000.0
            minimum: -1000000.0
          type: array
          maxItems: 2
          minItems: 2
          title: Position
      additionalProperties: false
      type: object
      required:
      - id
      - position
      title: SnapshotAgent
    SnapshotRequest:
      properties:
        groups:
          items:
            items:
              type: string
              maxLength: 64
              minLength: 1
            type: array
          type: array
          title: Groups
          description: agents walking together, by id
        obstacles:
          anyOf:
          - $ref: '#/components/schemas/ObstaclesIn'
          - type: 'null'
        destinations:
          items:
            prefixItems:
            - type: number
              maximum: 1000000.0
              minimum: -1000000.0
            - type: number
              maximum: 1000000.0
              minimum: -1000000.0
            type: array
            maxItems: 2
            minItems: 2
          type: array
          title: Destinations
          description: known destinations (extra goal hypotheses)
        horizon_steps:
          type: integer
          maximum: 12.0
          minimum: 1.0
          title: Horizon Steps
          default: 12
        modules:
          items:
            type: string
            enum:
            - goal
            - obstacle
            - pedestrian
            - group
          type: array
          title: Modules
        modes:
          type: integer
          maximum: 9.0
          minimum: 1.0
          title: Modes
          description: 'futures per predicted agent. 1: the single future (`trajectory`).
            M > 1: also `modes`, the M most probable futures, most probable first,
            each with its probability, and `mode_remainder`, the probability of the
            futures not returned. A person''s candidate futures are the single future''s
            goal and the IMM''s goal hypotheses, their probabilities calibrated on
            the model''s training scenes (the card''s `mode_calibration`). Mode m
            rolls out every person of the scene toward their own m-th mode, all M
            in one engine call: each person''s probabilities are their own, not a
            joint distribution over people.'
          default: 1
        frame_id:
          anyOf:
          - type: string
            maxLength: 128
          - type: 'null'
          title: Frame Id
        plans:
          items:
            $ref: '#/components/schemas/PlanIn'
          type: array
          title: Plans
          description: 'agents whose future is known (the robot''s own plan): they
            move along it, everyone else reacts to them through the same pedestrian
            force, and they need no history beyond their position now'
        candidates:
          items:
            $ref: '#/components/schemas/CandidateIn'
          type: array
          maxItems: 16
          title: Candidates
          description: 'alternative plans for the same scene, answered in the same
            engine call: each with everyone''s predicted futures under it and how
            close it comes to them'
        clearance_m:
          type: number
          maximum: 100.0
          exclusiveMinimum: 0.0
          title: Clearance M
          description: '[m] a candidate''s `first_step_within_clearance` is the first
            step some predicted person is closer than this'
          default: 0.5
        timestamp:
          type: number
          title: Timestamp
          description: '[s], increasing within a session'
        agents:
          items:
            $ref: '#/components/schemas/SnapshotAgent'
          type: array
          minItems: 1
          title: Agents
      additionalProperties: false
      type: object
      required:
      - timestamp
      - agents
      title: SnapshotRequest
    TrackState:
      properties:
        id:
          type: string
          title: Id
        observations:
          type: integer
          title: Observations
        last_seen:
          type: number
          title: Last Seen
        goal:
          anyOf:
          - $ref: '#/components/schemas/GoalOut'
          - type: 'null'
        hypotheses:
          items:
            prefixItems:
            - type: number
              maximum: 1000000.0
              minimum: -1000000.0
            - type: number
              maximum: 1000000.0
              minimum: -1000000.0
            type: array
            maxItems: 2
            minItems: 2
          type: array
          title: Hypotheses
        probabilities:
          items:
            type: number
          type: array
          title: Probabilities
      type: object
      required:
      - id
      - observations
      - last_seen
      title: TrackState
    VelocityNoiseOut:
      properties:
        ratio:
          type: number
          title: Ratio
          description: 'λ = σ²/q, position noise over velocity change per 0.4 s (dimensionless):
            0 follows the last displacement, larger fits a smoother line through the
            2.8 s track'
        history_snapshots:
          type: integer
          title: History Snapshots
          description: earlier snapshots of the session (one per 0.4 s, the last 30
            s) pooled with this one's tracks; 0 for a stateless request
      type: object
      required:
      - ratio
      - history_snapshots
      title: VelocityNoiseOut
      description: 'How the start velocities were estimated: a Kalman filter whose
        noise ratio is measured

        from the second differences of the tracks (sfmgnet/nn/kinematics.py).'
    FieldError:
      properties:
        field:
          description: the offending field, e.g. agents[0].position; 'body' for the
            whole body
          title: Field
          type: string
        reason:
          title: Reason
          type: string
      required:
      - field
      - reason
      title: FieldError
      type: object
    ProblemDetails:
      description: 'An RFC 9457 problem, as every error of the API is answered (``application/problem+

        json``).'
      properties:
        type:
          description: 'https://sfmgnet.invalid/problems/<kind>: the kind of problem,
            stable across versions (what a client branches on)'
          title: Type
          type: string
        title:
          description: short, fixed per kind
          title: Title
          type: string
        status:
          title: Status
          type: integer
        detail:
          description: this occurrence, naming the field and the reason
          title: Detail
          type: string
        instance:
          description: the request path
          title: Instance
          type: string
        errors:
          anyOf:
          - items:
              $ref: '#/components/schemas/FieldError'
            type: array
          - type: 'null'
          default: null
          description: each invalid field (422, 409)
          title: Errors
      required:
      - type
      - title
      - status
      - detail
      - instance
      title: ProblemDetails
      type: object
