"""The whole graph fuzzed: every input topic, every parameter, the action (sim backend).

Shared by ``benchmarks/bench_fuzz.py`` (5000 messages per topic) and
``test/test_graph_fuzz.py`` (200). ``bringup --sim`` runs the robot ellipse
with the odometry's motion-capture fusion on and the sim's capture emulated
(so ``mocap/pose`` has a subscriber), the hardware node writing its DAC log.
`FuzzGraph` finds the topics to fuzz in the graph itself: every topic any
node subscribes to (``get_subscriber_names_and_types_by_node``), ``estop``
left out (true latches by design). Each topic in turn gets ``count`` bad
messages (`benchmarks.fuzz_values`: NaN, inf, huge values, wrong frames, past
and future stamps, duplicated and reordered samples, short and long arrays,
and on the topics the nodes read raw random, cut and padded bytes); then every
declared parameter of every node gets its bad values through
``set_parameters``, each accepted one set back; then ``trajectory_node/run``
gets goals with bad values. Judged from the product's own records:

- a node gone from the graph, or bringup exited (``lost``, after each topic);
- a DAC write (the hardware node's ``write_log_path``) or an
  ``applied_voltage`` of ``wheel_states`` (the product's, told from the
  fuzzer's own by the writer's source timestamp) non-finite or beyond
  ``output.model_limit_v`` (``bad_voltage``, by the topic fuzzed then);
- a parameter value refused with an empty reason (``no_reason``), or a NaN,
  out-of-range or wrong-type value accepted (``accepted_bad``);
- a goal that is not aborted with a message (``goal_ran``);
- ``recovery_s``: from the fuzzer's last message to the first DAC write after
  it that starts 0.3 s of writes all driving (the stop benchmark's rule) [s].
"""

import math
import os
import random
import threading
import time

RAW_TOPICS = ("/polar_pose", "/wheel_voltage_cmd")  # read raw: controller, hardware
LEFT_OUT = ("/estop",)  # true latches by design
KNOWN_INPUTS = ("/cmd_vel", "/pose_correction", "/mocap/pose", "/reference", "/polar_pose",
                "/wheel_states", "/controller_state", "/wheel_voltage_cmd")
PRODUCT_NODES = ("hardware_node", "odometry_node", "trajectory_node", "controller_node",
                 "bringup_monitor")
FUZZER = "graph_fuzzer"
RECOVERY_LIMIT_S = 2.0


class FuzzGraph:
    """``bringup --sim`` and the fuzzer's node on ``domain``; use as a context manager."""

    def __init__(self, domain, log_dir, seed=1):
        self.domain = domain
        self.log_dir = log_dir
        self.rng = random.Random(seed)
        self.write_log = os.path.join(log_dir, "writes.log")
        self.log = os.path.join(log_dir, "bringup.log")
        self.proc = None
        self.templates = {}
        self.states = []  # (source timestamp [s], WheelState) of the product's wheel_states
        self.lock = threading.Lock()
        self.windows = []  # (topic, wall start, wall end)
        self.limit = None
        self.spin_error = None

    # -- set up -------------------------------------------------------------------------
    def __enter__(self):
        import rclpy
        from rclpy.executors import MultiThreadedExecutor

        from rosproc import executable, start

        self.proc = start([executable("bringup"), "--sim", "--status-period", "0",
                           "-p", "odometry_node:fusion.enabled:=true",
                           "-p", "hardware_node:sim.mocap.enabled:=true",
                           "-p", f"hardware_node:write_log_path:={self.write_log}"],
                          self.domain, log_path=self.log)
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=self.domain)
        self.node = rclpy.create_node(FUZZER, context=self.ctx)
        self.executor = MultiThreadedExecutor(num_threads=2, context=self.ctx)
        self.executor.add_node(self.node)
        self._run = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()
        self._watch_judged_topics()
        return self

    def __exit__(self, *exc):
        from rosproc import stop

        self._run = False
        self._thread.join(2.0)
        self.node.destroy_node()
        import rclpy

        rclpy.try_shutdown(context=self.ctx)
        self.exit_code = stop(self.proc)
        return False

    def _spin(self):
        try:
            while self._run and self.ctx.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except Exception as exc:  # noqa: BLE001 - said by `run`: nothing heard is no result
            self.spin_error = exc

    def _watch_judged_topics(self):
        from rclpy.qos import QoSProfile, qos_profile_sensor_data

        from omni_polar_msgs.msg import WheelState

        sensor = QoSProfile(depth=1000, reliability=qos_profile_sensor_data.reliability)
        self.node.create_subscription(WheelState, "wheel_states", self._on_state, sensor)

    def _on_state(self, msg, info):
        # The writer's source timestamp [s] (wall clock, one machine): sorts the product's
        # messages from the fuzzer's own (all written before the fuzzer's stop).
        with self.lock:
            self.states.append((info["source_timestamp"] * 1e-9, msg))

    def wait_driving(self, timeout=40.0):
        """Wait until wheel_states carry non-zero voltages; return whether they did."""
        from rosproc import wait_for

        def driving():
            with self.lock:
                recs = self.states[-5:]
            return len(recs) == 5 and any(abs(v) > 0.05 for _, m in recs
                                          for v in m.applied_voltage)
        return wait_for(driving, timeout)

    def alive(self):
        """Return the product nodes missing from the graph, and bringup's exit code (None)."""
        names = {n for n, _ in self.node.get_node_names_and_namespaces()}
        return sorted(set(PRODUCT_NODES) - names), self.proc.poll()

    def discover(self, timeout=15.0):
        """Return ``{topic: type name}`` of every topic a product node subscribes to.

        Waits (up to ``timeout`` s) until the known inputs are all there: discovery of
        a fresh participant can take one announcement period.
        """
        deadline = time.monotonic() + timeout
        while True:
            topics = {}
            for name, ns in self.node.get_node_names_and_namespaces():
                if name == FUZZER or name.startswith("_"):
                    continue
                try:
                    subs = self.node.get_subscriber_names_and_types_by_node(name, ns)
                except Exception:  # noqa: BLE001 - a node that left meanwhile
                    continue
                for topic, types in subs:
                    topics.setdefault(topic, types[0])
            done = set(KNOWN_INPUTS) <= set(topics)
            if done or time.monotonic() > deadline:
                return {t: k for t, k in sorted(topics.items()) if t not in LEFT_OUT}
            time.sleep(0.5)

    def read_limit(self):
        """Return the hardware node's ``output.model_limit_v`` [V] (read before any fuzzing)."""
        values = self._call("hardware_node", "get_parameters", names=["output.model_limit_v"])
        self.limit = values.values[0].double_value
        return self.limit

    # -- topics -------------------------------------------------------------------------
    def capture_templates(self, topics, seconds=1.5):
        """Keep one real message of each topic (a template to mutate), else a default."""
        from rclpy.qos import qos_profile_sensor_data

        from benchmarks.fuzz_values import message_class

        # Nothing made here is destroyed while the fuzzer runs: destroyed from this thread
        # while the spinning one waits on it, rclpy raised there (InvalidHandle) and the
        # judged topics went unheard.
        keep = {"on": True}

        def take(topic, msg):
            if keep["on"]:
                self.templates[topic] = msg

        for topic, type_name in topics.items():
            cls = message_class(type_name)
            self.templates[topic] = cls()
            # Best-effort: it hears reliable and best-effort writers alike (wheel_states).
            self.node.create_subscription(cls, topic, lambda m, t=topic: take(t, m),
                                          qos_profile_sensor_data)
        time.sleep(seconds)
        keep["on"] = False

    def fuzz_topic(self, topic, type_name, count, rate_hz=2000.0):
        """Publish ``count`` bad messages on ``topic``; return ``{kind: sent}``.

        A duplicate and a reordered pair count as the two messages they are.
        """
        from rclpy.serialization import serialize_message

        from benchmarks import fuzz_values as fv

        cls = fv.message_class(type_name)
        pub = self.node.create_publisher(cls, topic, 10)
        kinds = fv.MESSAGE_KINDS + (fv.BYTES_KINDS if topic in RAW_TOPICS else ())
        template = self.templates.get(topic) or cls()
        sent = {}
        t0 = time.time()
        previous = template
        period = 1.0 / rate_hz
        start = time.monotonic()
        i = total = 0
        while total < count:
            kind = self.rng.choice(kinds)
            if kind in fv.BYTES_KINDS:
                out = [fv.mutate_bytes(self.rng, serialize_message(template), kind)]
            elif kind == "duplicate":
                out = [previous, previous]
            elif kind == "reorder":
                a = fv.mutate(self.rng, template, "one_value", time.time())
                b = fv.mutate(self.rng, template, "stamp_past", time.time())
                out = [a, b] if self.rng.random() < 0.5 else [b, a]
            else:
                out = [fv.mutate(self.rng, template, kind, time.time())]
            out = out[:count - total]
            for m in out:
                pub.publish(m)
            total += len(out)
            i += 1
            if not isinstance(out[-1], bytes):
                previous = out[-1]
            sent[kind] = sent.get(kind, 0) + len(out)
            time.sleep(max(0.0, start + i * period - time.monotonic()))
        self.windows.append((topic, t0, time.time()))
        time.sleep(0.2)  # the last ones delivered before the next topic's
        return sent

    # -- parameters ---------------------------------------------------------------------
    def _call(self, node, service, timeout=20.0, **fields):
        from rcl_interfaces import srv

        kinds = {"list_parameters": srv.ListParameters, "describe_parameters":
                 srv.DescribeParameters, "get_parameters": srv.GetParameters,
                 "set_parameters": srv.SetParameters}
        kind = kinds[service]
        client = self._clients.get((node, service)) if hasattr(self, "_clients") else None
        if client is None:
            self._clients = getattr(self, "_clients", {})
            client = self.node.create_client(kind, f"/{node}/{service}")
            self._clients[(node, service)] = client
            if not client.wait_for_service(timeout_sec=timeout):
                raise RuntimeError(f"/{node}/{service} is not there")
        req = kind.Request(**fields)
        future = client.call_async(req)
        deadline = time.monotonic() + timeout
        while not future.done() and time.monotonic() < deadline:
            time.sleep(0.002)
        if not future.done():
            client.remove_pending_request(future)
            raise RuntimeError(f"/{node}/{service}: no answer within {timeout} s")
        return future.result()

    def fuzz_parameters(self, node):
        """Set every declared parameter of ``node`` to each of its bad values.

        Returns ``{"params", "sets", "refused", "no_reason", "accepted",
        "accepted_bad", "examples"}``: an accepted value is set back at once.
        """
        from rcl_interfaces.msg import Parameter

        from benchmarks import fuzz_values as fv

        names = list(self._call(node, "list_parameters").result.names)
        descs = self._call(node, "describe_parameters", names=names).descriptors
        values = self._call(node, "get_parameters", names=names).values
        out = {"params": len(names), "sets": 0, "refused": 0, "no_reason": 0, "accepted": 0,
               "accepted_bad": 0, "examples": []}
        trials = {name: fv.bad_parameter_values(desc, value)
                  for name, desc, value in zip(names, descs, values)}
        current = dict(zip(names, values))
        # One request per round, one value for each parameter: the service sets them one
        # by one (each its own result), so a round costs one round trip, not hundreds.
        for k in range(max(len(v) for v in trials.values())):
            batch = [(name, *vals[k]) for name, vals in trials.items() if k < len(vals)]
            results = self._call(node, "set_parameters", parameters=[
                Parameter(name=name, value=bad) for name, _, bad in batch]).results
            back = []
            for (name, label, _), res in zip(batch, results):
                out["sets"] += 1
                if res.successful:
                    out["accepted"] += 1
                    bad = fv.value_is_bad(label)
                    out["accepted_bad"] += bad
                    out["examples"].append(f"{name} {label} accepted"
                                           + ("" if bad else " (unusual, not out of range)"))
                    back.append(Parameter(name=name, value=current[name]))
                else:
                    out["refused"] += 1
                    if not res.reason.strip():
                        out["no_reason"] += 1
                        out["examples"].append(f"{name} {label}: refused without a reason")
            if back:
                for prm, res in zip(back, self._call(node, "set_parameters",
                                                      parameters=back).results):
                    if not res.successful:
                        out["examples"].append(f"{prm.name}: not set back ({res.reason})")
        return out

    # -- the action ---------------------------------------------------------------------
    def fuzz_action(self, count, timeout=10.0):
        """Send ``count`` goals with bad values; return ``{"sent", "aborted", "goal_ran"}``."""
        from action_msgs.msg import GoalStatus
        from rclpy.action import ActionClient

        from omni_polar_msgs.action import RunTrajectory

        client = ActionClient(self.node, RunTrajectory, "/trajectory_node/run")
        if not client.wait_for_server(timeout_sec=timeout):
            raise RuntimeError("/trajectory_node/run is not there")
        out = {"sent": 0, "aborted": 0, "rejected": 0, "goal_ran": 0, "examples": []}
        bad_numbers = (math.nan, math.inf, -math.inf, -1.0, 0.0, -1e308)
        texts = ("", "nowhere", "0.2 + ", "phi/0", "__import__('os')", "x" * 5000, "\u00e9")
        for i in range(count):
            goal = RunTrajectory.Goal()
            goal.scenario = self.rng.choice(texts + ("ellipse-robot",))
            goal.curve = self.rng.choice(texts)
            goal.mode = self.rng.choice(("", "tracking", "velocity", "nonsense"))
            # Every goal has a bad duration or settle time (a good scenario may still run).
            goal.duration = self.rng.choice(bad_numbers)
            goal.settle_time = self.rng.choice((2.0, math.nan, -1.0, math.inf)) if i % 2 \
                else 2.0
            out["sent"] += 1
            handle = self._wait(client.send_goal_async(goal), timeout)
            if not handle.accepted:
                out["rejected"] += 1
                continue
            result = self._wait(handle.get_result_async(), timeout)
            if result.status == GoalStatus.STATUS_ABORTED and result.result.message:
                out["aborted"] += 1
            else:
                out["goal_ran"] += 1
                out["examples"].append(f"goal {goal.duration} {goal.settle_time!r}: status "
                                       f"{result.status} {result.result.message!r}")
        self._action_client = client  # kept (see `capture_templates`)
        return out

    @staticmethod
    def _wait(future, timeout):
        deadline = time.monotonic() + timeout
        while not future.done() and time.monotonic() < deadline:
            time.sleep(0.005)
        if not future.done():
            raise RuntimeError("no answer from trajectory_node/run")
        return future.result()

    # -- judgement ----------------------------------------------------------------------
    def bad_voltages(self):
        """Return ``{topic fuzzed then: count}`` of bad applied voltages (DAC log, states)."""
        from rosproc import read_writes

        def bad(vs):
            return any(not math.isfinite(v) or abs(v) > self.limit + 1e-9 for v in vs)

        def window(t):
            for topic, t0, t1 in self.windows:
                if t0 <= t <= t1 + 0.5:
                    return topic
            return "between"

        out = {}
        for t, volts in read_writes(self.write_log):
            if bad(volts):
                out[window(t)] = out.get(window(t), 0) + 1
        with self.lock:
            states = list(self.states)
        fuzzed = [(t0, t1) for topic, t0, t1 in self.windows if topic == "/wheel_states"]
        for t, m in states:
            if any(t0 <= t <= t1 + 0.5 for t0, t1 in fuzzed):
                continue  # the fuzzer's own are among them: the DAC log covers this span
            if bad(m.applied_voltage):
                out[window(t)] = out.get(window(t), 0) + 1
        return out

    def recovery(self, t_stop, timeout=6.0):
        """Return the time [s] from ``t_stop`` (wall) until the graph drives again, or None.

        On the hardware node's own DAC log, as the stop benchmark judges it
        (`benchmarks.stop_runs.resumed_at`): the first write after ``t_stop`` that
        starts 0.3 s of writes all driving. A listener of this busy process was seen to
        go deaf to a node after a burst; the product's record cannot.
        """
        from benchmarks.stop_runs import DRIVE_S, resumed_at
        from rosproc import read_writes, wait_for

        def first():
            t = resumed_at(read_writes(self.write_log), t_stop)
            return None if t is None else max(0.0, t - t_stop)

        wait_for(lambda: first() is not None, timeout + DRIVE_S)
        return first()

    def run(self, count, action_goals, log=print):
        """Fuzz it all; return the figures (see the module's doc).

        Parameters and goals first, then the topics one by one: after each, the nodes
        are counted and the time until the graph drives again is taken.
        """
        topics = self.discover()
        self.read_limit()
        params = {}
        for node in PRODUCT_NODES:
            t0 = time.monotonic()
            params[node] = self.fuzz_parameters(node)
            log(f"{node}: {params[node]} in {time.monotonic() - t0:.1f} s")
        action = self.fuzz_action(action_goals) if action_goals else None
        log(f"action: {action}")
        self.capture_templates(topics)
        rows = {}
        for topic, type_name in topics.items():
            t0 = time.monotonic()
            sent = self.fuzz_topic(topic, type_name, count)
            t_stop = self.windows[-1][2]
            recovery_s = self.recovery(t_stop)
            missing, code = self.alive()
            rows[topic] = {"type": type_name, "sent": sum(sent.values()), "kinds": sent,
                           "recovery_s": recovery_s,
                           "lost": missing + ([f"bringup exit {code}"] if code is not None
                                              else [])}
            log(f"{topic}: {rows[topic]['sent']} sent in {time.monotonic() - t0:.1f} s, "
                f"driving again {recovery_s} s, lost {rows[topic]['lost']}")
        if self.spin_error is not None:
            raise RuntimeError(f"the fuzzer's own node stopped spinning: {self.spin_error!r}")
        missing, code = self.alive()
        return {"topics": rows, "params": params, "action": action,
                "voltages": self.bad_voltages(), "recovery_s": recovery_s,
                "lost_at_end": missing + ([f"bringup exit {code}"] if code is not None else []),
                "limit": self.limit}

def table(fig):
    """Return the Markdown tables of `FuzzGraph.run`'s figures."""
    volts = fig["voltages"]
    out = ["| topic | type | sent | nodes lost | bad applied voltages | driving again [s] |",
           "|---|---|---|---|---|---|"]
    for topic, row in fig["topics"].items():
        rec = row["recovery_s"]
        out.append(f"| `{topic}` | {row['type']} | {row['sent']} | "
                   f"{', '.join(row['lost']) or 0} | {volts.get(topic, 0)} | "
                   f"{'never' if rec is None else f'{rec:.3f}'} |")
    out += ["", "| node | parameters | values set | refused | refused without reason | "
            "accepted (set back) | accepted NaN, out of range or wrong type |",
            "|---|---|---|---|---|---|---|"]
    for node, p in fig["params"].items():
        out.append(f"| {node} | {p['params']} | {p['sets']} | {p['refused']} | "
                   f"{p['no_reason']} | {p['accepted']} | {p['accepted_bad']} |")
    a = fig["action"]
    if a:
        out += ["", f"RunTrajectory goals with bad values: {a['sent']} sent, {a['aborted']} "
                f"aborted with a message, {a['rejected']} rejected, {a['goal_ran']} ran."]
    rec = fig["recovery_s"]
    out += ["", f"Bad applied voltages between topics: {volts.get('between', 0)}. "
            f"Nodes lost at the end: {', '.join(fig['lost_at_end']) or 'none'}. Driving again "
            f"{'never' if rec is None else f'{rec:.3f} s'} after the fuzzer's last input "
            f"(limit {RECOVERY_LIMIT_S:g} s)."]
    return "\n".join(out)
