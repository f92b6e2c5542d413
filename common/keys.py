"""Every Zenoh key expression of a run, built in one place.

    etc/<run>/plant/measurement        plant -> observer        every sample
    etc/<run>/observer/estimate        observer -> plant        every sample
    etc/<run>/link/sample/<joint>      sensor -> controller     gated (ETM-p or ETM-nu)
    etc/<run>/link/command/<joint>     controller -> actuator   gated (answer to a sample)
    etc/<run>/sync/nocommand/<joint>   controller -> plant      lockstep: a sample was lost
    etc/<run>/truth, stats/<node>, alive/<node>, sync/end     not control traffic
"""

from __future__ import annotations

MEASUREMENT, ESTIMATE, SAMPLE, COMMAND = "measurement", "estimate", "sample", "command"
NOCOMMAND = "nocommand"                    # the lockstep's sync channel, per joint
TRUTH = "truth"                            # ground truth for the monitor, never control traffic
LINKS = (MEASUREMENT, ESTIMATE, SAMPLE, COMMAND)
GATED = (SAMPLE, COMMAND)
PER_JOINT = (SAMPLE, COMMAND, NOCOMMAND)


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
        assert joint is not None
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

    def alive(self, node: str) -> str:
        return f"{self.root}/alive/{node}"

    def sync(self, what: str) -> str:
        return f"{self.root}/sync/{what}"


def access_control(run_id: str, n_joints: int) -> dict:
    """The router's default-deny ACL for a run: exactly the flows of DESIGN.md section 3, by
    certificate common name. Built from these keys, so it cannot drift from what the nodes use.

    At the router, `ingress` is what a session sends in and `egress` what the router passes on;
    a put needs both, and so does the declaration of the subscriber it is routed to (or the
    publisher filters the put at its source).
    """
    k = Keys(run_id, n_joints)
    flows = [  # (publisher, key expressions, subscribers)
        ("plant", [k.measurement], ["observer", "monitor"]),
        ("plant", [f"{k.root}/link/sample/*"], ["controller", "monitor"]),
        ("plant", [k.truth, k.report, k.sync("end")], ["observer", "controller", "monitor"]),
        ("observer", [k.estimate], ["plant", "monitor"]),
        ("controller", [f"{k.root}/link/command/*", f"{k.root}/sync/nocommand/*"],
         ["plant", "monitor"]),
    ]
    rules: list[dict] = []
    policies: list[dict] = []

    def allow(subject: str, messages: list[str], flow: str, key_exprs: list[str]) -> None:
        rid = f"r{len(rules)}"
        rules.append({"id": rid, "messages": messages, "flows": [flow], "permission": "allow",
                      "key_exprs": key_exprs})
        policies.append({"rules": [rid], "subjects": [subject]})

    for pub, kes, subs in flows:
        allow(pub, ["put"], "ingress", kes)
        allow(pub, ["declare_subscriber"], "egress", kes)
        for s in subs:
            allow(s, ["put"], "egress", kes)
            allow(s, ["declare_subscriber"], "ingress", kes)
    # the monitor may subscribe to anything of a run and publish nothing
    allow("monitor", ["declare_subscriber"], "ingress", [f"{k.root}/**"])
    allow("monitor", ["put"], "egress", [f"{k.root}/**"])
    roles = ["plant", "observer", "controller", "monitor"]
    for r in roles:   # liveliness: each its own token, everyone sees all of the run's
        allow(r, ["liveliness_token"], "ingress", [k.alive(r)])
        allow(r, ["liveliness_token", "declare_liveliness_subscriber", "liveliness_query"],
              "egress", [k.alive("*")])
        allow(r, ["declare_liveliness_subscriber", "liveliness_query"], "ingress", [k.alive("*")])
        allow(r, ["liveliness_token"], "egress", [k.alive("*")])
    for r in ("observer", "controller"):   # the plant gathers their counters
        allow(r, ["declare_queryable", "reply"], "ingress", [k.stats(r)])
        allow(r, ["query"], "egress", [k.stats(r)])
        allow("plant", ["query"], "ingress", [k.stats(r)])
        allow("plant", ["declare_queryable", "reply"], "egress", [k.stats(r)])
    subjects = [{"id": r, "cert_common_names": [r]} for r in roles]
    for p in policies:
        p["subjects"] = [p["subjects"][0]]
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}
