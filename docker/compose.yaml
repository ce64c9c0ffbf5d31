# quadsim + an rclpy commander, from the repo root:
#   docker compose -f docker/compose.yaml up --build --exit-code-from commander
# (the commander flies tests/python/examples/fly_mission.py, hover then square, in real time, and
# exits; --exit-code-from stops sim then, which finalizes its recording).
#   ROS_DOMAIN_ID=7 docker compose -f docker/compose.yaml up      # another ROS domain
# The recordings stay in the `recordings` volume (docker compose -f docker/compose.yaml run --rm
# --entrypoint ls sim -l /data/recordings).
#
# Networking: the commander joins the sim container's network namespace (network_mode
# service:sim), so the node and the commander discover each other there, and sim sits on an
# internal network (no gateway, no published ports): DDS multicast reaches neither the LAN nor
# another project's containers, and never leaves the host. No host networking.
name: quadsim

services:
  sim:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: quadsim:latest
    command: ["run"]
    environment:
      ROS_DOMAIN_ID: ${ROS_DOMAIN_ID:-0}
    volumes:
      - recordings:/data/recordings
    networks:
      - dds
    # SCHED_FIFO and mlockall for the unprivileged user, where the host permits (the node falls
    # back to normal scheduling and says so otherwise).
    ulimits:
      rtprio: 99
      memlock: -1
    stop_signal: SIGTERM
    stop_grace_period: 10s

  commander:
    build:
      context: ..
      dockerfile: docker/jazzy/Dockerfile
      # The quadsim binary comes from the sim service's image.
      additional_contexts:
        quadsim: service:sim
    image: quadsim-jazzy:latest
    network_mode: "service:sim"
    depends_on:
      - sim
    environment:
      ROS_DOMAIN_ID: ${ROS_DOMAIN_ID:-0}
      # rclpy on Jazzy's default RMW, rmw_fastrtps_cpp (the image has no other); the node's
      # ~/reset and ~/step answer it in that RMW's request/reply form
      QUADSIM_COMMANDER_BACKEND: rclpy
    command: ["python3", "tests/python/examples/fly_mission.py", "--backend", "rclpy"]

networks:
  dds:
    internal: true

volumes:
  recordings:
