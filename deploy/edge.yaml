# The edge PC: the Zenoh router (brian router) and deliberation, a client of it.
# Two-host layout (docs/deployment.md): `brian router --profile edge` on the edge PC, then
# `brian up --profile edge` there and `brian up --profile robot --connect tls/EDGE:7447` on the robot.
# Every link is mutual TLS (certificates from `brian certs`, common name = service name) and the
# router enforces the access control generated from the topic catalogue (common/security.py).
# Move a service between hosts by moving it between the two deploy.services lists.
# Override any value with BRIAN_<SECTION>__<KEY>, e.g. BRIAN_NETWORK__ROUTER='["tls/10.0.0.2:7447"]'.
common:
  robot: ${BRIAN_ROBOT:brian1}
  time_scale: 1.0
  seed: 0
# The robot's simulated backends need the sim service on one of the hosts
# (docs/deployment.md, "Simulated or real sensors").
deploy:
  services: [deliberation]
network:
  layout: router
  # The edge PC's address as the robot reaches it; it must be in the router certificate's
  # names (brian certs --san EDGE_IP_OR_NAME).
  router: ["${BRIAN_ROUTER:tls/edge.local:7447}"]
  # Where the router listens (all of the edge PC's addresses; clients dial network.router).
  router_listen: ["${BRIAN_ROUTER_LISTEN:tls/0.0.0.0:7447}"]
  access_control: true
  tls:
    ca: ${BRIAN_CERTS:/etc/brian/certs}/ca.pem
    cert: "${BRIAN_CERTS:/etc/brian/certs}/{name}.pem"   # {name}: the service, router, tool or operator
    key: "${BRIAN_CERTS:/etc/brian/certs}/{name}.key"
    mtls: true
services:
  vision:
    # The real detector on rendered frames of the simulated world (docs/vision.md); set
    # detector: oracle for the simulated world's board without a camera, or source: camera
    # (with camera: {device: 0}) for a webcam looking at a printed mat.
    detector: sift
    source: renderer
    deck: default
  speech:
    recognizer: sim
  physio:
    source: sim              # sim | ble | serial | replay: see docs/physio.md
    # A Bluetooth LE chest strap (Heart Rate Profile); no address: the strongest one in range.
    # ble: {address: null, name: null, adapter: null}
    # A sensor printing one reading per line, e.g. an Arduino with a pulse sensor.
    # serial: {port: /dev/ttyUSB0, baudrate: 115200, format: number}
    # A recording, played in its own time (record one with: brian physio record FILE).
    # replay: {path: recordings/session.jsonl, speed: 1.0}
    # record_to: recordings/physio-{time}.jsonl
  deliberation:
    policy: maxq          # the learned policy (stage 1 trained on first use), personalised on-line
  actuation:
    driver: virtual        # drawn face: PNG keyframes under <data_dir>/actuation/<run>/face, streamed on actuation/face
    tts: espeak            # espeak-ng; "piper" needs the optional piper-tts extra (GPL)
    audio: auto            # the sound device if there is one, else WAV files under <data_dir>/actuation/<run>/audio
  sim:
    profile: default
