"""Command broadcast bookkeeping of the lead (thesis 1.3.2 / 2.3.1): sequence numbers, acknowledgements, retransmission.

ROS-free. Every command_period a new command goes to each barrel; a command not acknowledged
(BarrelStatus.last_accepted_seq >= its seq) within ack_timeout is sent again, at most
max_retransmissions times within the period. A barrel that has sent no authentic status for
link_timeout (statuses come at status_rate, 4 Hz) has lost its radio link (docs/reliability.md).
"""
from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class Link:
    """The lead's view of its radio link to one barrel."""
    barrel_id: int
    boot_id: int = 0             # the barrel's boot id from its newest authentic status (0: none yet)
    seq: int = 0                 # seq of the newest command issued
    sent_time: float | None = None
    acked_seq: int = 0
    retransmissions: int = 0     # of the newest command
    total_retransmissions: int = 0
    rejected: dict = field(default_factory=dict)   # seq -> reason detail, for commands of ours the barrel refused
    heard: float | None = None   # time of the newest authentic status (None: none yet)
    lost: bool = False           # silent for longer than the link timeout (until its next authentic status)

    @property
    def acknowledged(self) -> bool:
        return self.acked_seq >= self.seq

    def issue(self, now: float) -> int:
        self.seq += 1
        self.sent_time, self.retransmissions = now, 0
        return self.seq

    def acknowledge(self, last_accepted_seq: int, last_rejected_seq: int = 0, detail: str = "",
                    refusal: bool = True) -> bool:
        """Take a status's acknowledgement. True if it newly reports a refusal of a command of ours that the barrel
        has not accepted (acked_seq < last_rejected_seq <= seq). A rejection of any other seq is a stranger's message
        (forged, replayed, or a guessed seq) and says nothing about ours; refusal=False marks a reason that is a
        link error or an authentication failure, which a stranger can cause for our own seq by racing us, so it is
        not taken as the barrel refusing our command either (the retransmission decides)."""
        self.acked_seq = max(self.acked_seq, last_accepted_seq)
        if not (refusal and self.acked_seq < last_rejected_seq <= self.seq) or last_rejected_seq in self.rejected:
            return False
        self.rejected[last_rejected_seq] = detail
        return True

    def heard_from(self, now: float) -> bool:
        """An authentic status arrived; True if the link had been lost (it is back)."""
        back, self.heard, self.lost = self.lost, now, False
        return back

    def newly_lost(self, now: float, link_timeout: float) -> bool:
        """True once when the barrel has been silent for more than link_timeout since its last status."""
        if self.lost or self.heard is None or now - self.heard <= link_timeout:
            return False
        self.lost = True
        return True

    def due_for_retransmission(self, now: float, ack_timeout: float, max_retransmissions: int) -> bool:
        if self.acknowledged or self.sent_time is None or self.retransmissions >= max_retransmissions:
            return False
        return now - self.sent_time >= ack_timeout * (self.retransmissions + 1)

    def retransmitted(self) -> None:
        self.retransmissions += 1
        self.total_retransmissions += 1
