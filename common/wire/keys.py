"""Every Zenoh key expression of a run, built in one place.

    etc/<run>/plant/measurement        plant -> observer        every sample
    etc/<run>/observer/estimate        observer -> plant        every sample
    etc/<run>/link/sample/<joint>      sensor -> controller     gated (ETM-p or ETM-nu)
    etc/<run>/link/command/<joint>     controller -> actuator   gated (answer to a sample)
    etc/<run>/sync/nocommand/<joint>   controller -> plant      lockstep: a sample was lost
    etc/<run>/truth, stats/<node>, alive/<node>, sync/end     not control traffic
"""

from __future__ import annotations

from etc_cosim.protocol import (
    COMMAND,
    ESTIMATE,
    GATED,
    MEASUREMENT,
    NOCOMMAND,
    PER_JOINT,
    SAMPLE,
    TRUTH,
)


class Keys:
    def __init__(self, run_id: str, n_joints: int):
        self.run_id = run_id
        self.root = f"etc/{run_id}"
        self.measurement = f"{self.root}/plant/measurement"
        self.estimate = f"{self.root}/observer/estimate"
        self.sample = [f"{self.root}/link/sample/{j}" for j in range(n_joints)]
        self.command = [f"{self.root}/link/command/{j}" for j in range(n_joints)]
        self.nocommand = [f"{self.root}/sync/nocommand/{j}" for j in range(n_joints)]
        self.truth = f"{self.root}/truth"
        self.report = f"{self.root}/report"
        self._route: dict[str, tuple[str, int | None]] = {
            self.measurement: (MEASUREMENT, None), self.estimate: (ESTIMATE, None),
            self.truth: (TRUTH, None)}
        for j in range(n_joints):
            self._route[self.sample[j]] = (SAMPLE, j)
            self._route[self.command[j]] = (COMMAND, j)
            self._route[self.nocommand[j]] = (NOCOMMAND, j)

    def key(self, link: str, joint: int | None) -> str:
        """The key a message of `link` (and `joint`, on gated links) travels on."""
        if link == MEASUREMENT:
            return self.measurement
        if link == ESTIMATE:
            return self.estimate
        if link == TRUTH:
            return self.truth
        if joint is None:
            raise ValueError(f"the {link} link needs a joint")
        return self._per_joint(link)[joint]

    def _per_joint(self, link: str) -> list[str]:
        return {SAMPLE: self.sample, COMMAND: self.command, NOCOMMAND: self.nocommand}[link]

    def route(self, key: str) -> tuple[str, int | None] | None:
        """(link, joint) of a control key of this run, or None for any other key."""
        return self._route.get(key)

    def keys_of(self, link: str) -> list[str]:
        """Every key `link` uses: one per joint on the gated links."""
        if link in PER_JOINT:
            return list(self._per_joint(link))
        return [self.key(link, None)]

    def subscription(self, link: str) -> str:
        """The key expression that subscribes to every key of `link`."""
        if link in GATED:
            return f"{self.root}/link/{link}/*"
        if link == NOCOMMAND:
            return f"{self.root}/sync/{link}/*"
        return self.key(link, None)

    def stats(self, node: str) -> str:
        return f"{self.root}/stats/{node}"

    def alive(self, node: str, instance: str = "*") -> str:
        """The liveliness token of one process of `node` (one per start, so that a role that
        moved to another router can be told from a new process of it)."""
        return f"{self.root}/alive/{node}/{instance}"

    def sync(self, what: str) -> str:
        return f"{self.root}/sync/{what}"
