"""Helper process of test_queue: claim plans as fast as possible, print the ids claimed (JSON).

usage: python claim_race.py DATABASE_URL START_AT_EPOCH OUT_FILE
"""
import json
import sys
import time

from app import queue
from app.db import make_engine, make_sessionmaker


def main() -> None:
    url, start_at, out = sys.argv[1], float(sys.argv[2]), sys.argv[3]
    Session = make_sessionmaker(make_engine(url))
    me = queue.new_worker_id()
    with Session() as db:  # connect before the start line
        db.connection()
    time.sleep(max(0.0, start_at - time.time()))
    claimed = []
    while True:
        job = queue.claim(Session, me, lease_s=60)
        if job is None:
            break
        claimed.append([job.id, job.attempt])
    with open(out, "w") as f:
        json.dump({"worker": me, "claimed": claimed}, f)


if __name__ == "__main__":
    main()
