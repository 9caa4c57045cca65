# A match as containers: an eclipse/zenoh router, the simulator, the referee and four robots.
# Every service is a Zenoh client of the router (multicast scouting is off in cbrsoccer's
# sessions), so the same containers can run on several hosts: point ROUTER at one router.
#
#   SCENARIO=3 APPROACH=cbr TRIALS=20 SEED=1 docker compose up --build
#   docker compose run --rm referee scoreboard --db /data/cbrsoccer.db
#
x-robot: &robot
  image: cbrsoccer:latest
  depends_on: [zenoh]
  restart: "no"

services:
  zenoh:
    image: eclipse/zenoh:${ZENOH_VERSION:-1.10.2}
    command: ["--listen", "tcp/0.0.0.0:7447", "--no-multicast-scouting"]
    ports:
      - "7447:7447"

  sim:
    build: .
    image: cbrsoccer:latest
    depends_on: [zenoh]
    command:
      - sim
      - --router=${ROUTER:-tcp/zenoh:7447}
      - --match=${MATCH:-compose}
      - --clock=${CLOCK:-lockstep}
      - --connect-timeout=30

  attacker-a:
    <<: *robot
    command:
      - robot
      - --router=${ROUTER:-tcp/zenoh:7447}
      - --match=${MATCH:-compose}
      - --team=attack
      - --id=1
      - --role=attacker
      - --approach=${APPROACH:-cbr}
      - --connect-timeout=30

  attacker-b:
    <<: *robot
    command:
      - robot
      - --router=${ROUTER:-tcp/zenoh:7447}
      - --match=${MATCH:-compose}
      - --team=attack
      - --id=2
      - --role=attacker
      - --approach=${APPROACH:-cbr}
      - --connect-timeout=30

  defender:
    <<: *robot
    command:
      - robot
      - --router=${ROUTER:-tcp/zenoh:7447}
      - --match=${MATCH:-compose}
      - --team=defend
      - --id=1
      - --role=defender
      - --connect-timeout=30

  goalie:
    <<: *robot
    command:
      - robot
      - --router=${ROUTER:-tcp/zenoh:7447}
      - --match=${MATCH:-compose}
      - --team=defend
      - --id=2
      - --role=goalie
      - --connect-timeout=30

  referee:
    image: cbrsoccer:latest
    depends_on: [zenoh, sim, attacker-a, attacker-b, defender, goalie]
    command:
      - referee
      - --router=${ROUTER:-tcp/zenoh:7447}
      - --match=${MATCH:-compose}
      - --db=/data/cbrsoccer.db
      - --run=${RUN:-compose-${SCENARIO:-3}-${APPROACH:-cbr}-${SEED:-1}}
      - --scenario=${SCENARIO:-3}
      - --approach=${APPROACH:-cbr}
      - --trials=${TRIALS:-10}
      - --seed=${SEED:-1}
    volumes:
      - results:/data

volumes:
  results:
