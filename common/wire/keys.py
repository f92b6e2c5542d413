"""Every Zenoh key expression of a run, built in one place.

    etc/<run>/plant/measurement        plant -> observer        every sample
    etc/<run>/observer/estimate        observer -> plant        every sample
    etc/<run>/link/sample/<joint>      sensor -> controller     gated (ETM-p or ETM-nu)
    etc/<run>/link/command/<joint>     controller -> actuator   gated (answer to a sample)
    etc/<run>/sync/nocommand/<joint>   controller -> plant      lockstep: a sample was lost
    etc/<run>/truth, stats/<node>, alive/<node>, sync/end     not control traffic

A networked run (a network model, or a fleet) adds, per arm (the arm's root is etc/<run>/arm<i>
in a fleet, etc/<run> for one arm):

    <root>/net/<link>/<joint>       sender -> network         a link that crosses the network
    <root>/net/done                 plant -> network          every sample: done with k
    <root>/sync/tick                network -> plant          every sample: deliveries through t_k

and the network delivers on the usual keys, which the receivers subscribe to as before.
"""

from __future__ import annotations

from etc_cosim.protocol import (
    COMMAND,
    ESTIMATE,
    GATED,
    MEASUREMENT,
    NETDONE,
    NETTICK,
    NOCOMMAND,
    PER_JOINT,
    SAMPLE,
    TRUTH,
)


class Keys:
    """The keys of one run (of one arm of a fleet: `arm`). `via`: the links that cross the
    network: their senders send on <root>/net/..., the network on the usual keys."""

    def __init__(self, run_id: str, n_joints: int, arm: int | None = None,
                 via: tuple[str, ...] = ()):
        self.run_id = run_id
        self.arm, self.via = arm, via
        self.root = f"etc/{run_id}" if arm is None else f"etc/{run_id}/arm{arm}"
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
        self.net_done = f"{self.root}/net/done"
        self.tick = f"{self.root}/sync/tick"
        self._route[self.tick] = (NETTICK, None)
        # what enters the network: (link, joint) of each key, the done marker's too
        self.into_net: dict[str, tuple[str, int | None]] = {
            f"{self.root}/net/{link}/{j}": (link, j) for link in via for j in range(n_joints)}
        self.into_net[self.net_done] = (NETDONE, None)

    def key(self, link: str, joint: int | None) -> str:
        """The key a message of `link` (and `joint`, on gated links) travels on."""
        if link == MEASUREMENT:
            return self.measurement
        if link == ESTIMATE:
            return self.estimate
        if link == TRUTH:
            return self.truth
        if link == NETDONE:
            return self.net_done
        if link == NETTICK:
            return self.tick
        if link in self.via:
            return f"{self.root}/net/{link}/{joint}"
        return self.delivered(link, joint)

    def delivered(self, link: str, joint: int | None) -> str:
        """The key on which `link`'s receiver hears it (the network delivers on it)."""
        if joint is None:
            raise ValueError(f"the {link} link needs a joint")
        return self._per_joint(link)[joint]

    def _per_joint(self, link: str) -> list[str]:
        return {SAMPLE: self.sample, COMMAND: self.command, NOCOMMAND: self.nocommand}[link]

    def route(self, key: str) -> tuple[str, int | None] | None:
        """(link, joint) of a control key of this run, or None for any other key."""
        return self._route.get(key)

    def keys_of(self, link: str) -> list[str]:
        """Every key `link`'s sender sends on: one per joint on the gated links."""
        if link in PER_JOINT:
            return [self.key(link, j) for j in range(len(self.sample))]
        return [self.key(link, None)]

    def subscription(self, link: str) -> str:
        """The key expression that subscribes to every key of `link`."""
        if link in GATED:
            return f"{self.root}/link/{link}/*"
        if link == NOCOMMAND:
            return f"{self.root}/sync/{link}/*"
        if link == NETTICK:
            return self.tick
        return self.key(link, None)

    def stats(self, node: str) -> str:
        return f"{self.root}/stats/{node}"

    def alive(self, node: str, instance: str = "*") -> str:
        """The liveliness token of one process of `node` (one per start, so that a role that
        moved to another router can be told from a new process of it)."""
        return f"{self.root}/alive/{node}/{instance}"

    def sync(self, what: str) -> str:
        return f"{self.root}/sync/{what}"
