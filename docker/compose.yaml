# PX4 SITL (Gazebo, headless) + onboard daemon + ground station.
#   export VEHICLE_TOKEN=$(openssl rand -hex 24)   # the vehicle's link token (required)
#   docker compose -f docker/compose.yaml up --build
# then open http://127.0.0.1:8000. The operator token is generated on the first start and
# written to a file only the service user can read (not to the log):
#   docker compose -f docker/compose.yaml exec ground cat /var/lib/field-ground/operator-token
name: field-inspection

x-vehicle: &vehicle
  FIELD_DAEMON_VEHICLE_ID: ${VEHICLE_ID:-sitl-1}
  FIELD_DAEMON_VEHICLE_TOKEN: ${VEHICLE_TOKEN:?set VEHICLE_TOKEN to a long random secret}

services:
  px4-sitl:
    # Maintained headless PX4 SITL image; its argument is the address that receives the onboard
    # (API) MAVLink stream on UDP 14540, here the daemon's fixed address.
    image: ${PX4_SITL_IMAGE:-jonasvautherin/px4-gazebo-headless:1.14.3}
    command: ["172.30.0.20"]
    environment:
      PX4_HOME_LAT: ${PX4_HOME_LAT:-52.0338}
      PX4_HOME_LON: ${PX4_HOME_LON:-5.8757}
      PX4_HOME_ALT: ${PX4_HOME_ALT:-20.0}
    networks:
      field:
        ipv4_address: 172.30.0.10
    restart: unless-stopped

  ground:
    build:
      context: ..
      dockerfile: docker/ground.Dockerfile
    environment:
      FIELD_GROUND_VEHICLE_TOKENS: ${VEHICLE_ID:-sitl-1}=${VEHICLE_TOKEN:?set VEHICLE_TOKEN to a long random secret}
    ports:
      - "127.0.0.1:8000:8000"
    volumes:
      - ground-data:/var/lib/field-ground
    networks:
      field:
        ipv4_address: 172.30.0.30
    restart: unless-stopped

  daemon:
    build:
      context: ..
      dockerfile: docker/daemon.Dockerfile
    environment:
      <<: *vehicle
      FIELD_DAEMON_VEHICLE_URL: udpin://0.0.0.0:14540
      FIELD_DAEMON_GROUND_URL: ws://ground:8000/ws/vehicle
    volumes:
      - daemon-data:/var/lib/field-daemon
    depends_on:
      - px4-sitl
      - ground
    networks:
      field:
        ipv4_address: 172.30.0.20
    restart: unless-stopped

networks:
  field:
    ipam:
      config:
        - subnet: 172.30.0.0/24

volumes:
  ground-data:
  daemon-data:
