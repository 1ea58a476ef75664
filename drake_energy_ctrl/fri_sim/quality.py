"""What fri-sim makes of the client's replies: the connection quality it reports, and the session's reply statistics.

:class:`ReplyQuality` is a mixin of ``fri_sim/robot.py``'s ``FriRobotSimulator``.
The connection quality of each monitoring message comes from the share of
messages in the last ``quality_window`` that were not answered on time (the
on-time verdicts of ``fri_sim/replies.py``; a window not yet full counts its
empty places as misses), against this simulator's own thresholds
``excellent_miss_share``, ``good_miss_share`` and ``fair_miss_share``
(``fri_sim/config.py``; the real controller's are not published).  At the end
of a session the reply latencies of the book, of all messages and of those
sent while COMMANDING_ACTIVE, become the percentiles and shares of
:class:`~drake_energy_ctrl.fri_sim.config.RobotSimStats`; the shares are of the
messages sent, so unanswered ones count against them.
"""

import dataclasses

import numpy as np

from drake_energy_ctrl.stations.fri.codec import ConnectionQuality


class ReplyQuality:
    """Quality and reply statistics of the simulator (needs ``config``, ``stats``, ``_faults``, ``_book``)."""

    def _quality(self, window) -> ConnectionQuality:
        c = self.config
        if not window:
            return ConnectionQuality.POOR
        miss_share = 1.0 - sum(window) / c.quality_window  # an unfilled window counts as misses
        if miss_share <= c.excellent_miss_share:
            return ConnectionQuality.EXCELLENT
        if miss_share <= c.good_miss_share:
            return ConnectionQuality.GOOD
        if miss_share <= c.fair_miss_share:
            return ConnectionQuality.FAIR
        return ConnectionQuality.POOR

    def _finish_stats(self, state):
        stats = self.stats
        stats.final_state = int(state)
        stats.faults = dataclasses.asdict(self._faults.counts)
        everything = np.array(self._book.latencies)
        active = np.array([lat for lat, a in zip(self._book.latencies, self._book.active_flags) if a])
        # Shares are of the messages sent, so unanswered ones count against them.
        for prefix, latencies, sent in (("", everything, stats.sent), ("active_", active, stats.sent_active)):
            if latencies.size:
                setattr(stats, prefix + "latency_p50", float(np.percentile(latencies, 50)))
                setattr(stats, prefix + "latency_p99", float(np.percentile(latencies, 99)))
                setattr(stats, prefix + "latency_max", float(latencies.max()))
                denominator = max(sent, latencies.size)
                setattr(stats, prefix + "share_within_1ms", float(np.sum(latencies <= 1e-3)) / denominator)
                setattr(stats, prefix + "share_within_5ms", float(np.sum(latencies <= 5e-3)) / denominator)
