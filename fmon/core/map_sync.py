"""Fire-map synchronisation: whole-map snapshots that close the gaps lost deltas leave.

The paper (sec. 7) notes that its delta-only update "is not equipped to deal with" lost
fire update messages and suggests transmitting the whole fire map periodically. Each UAV
sends its map as ``pack_map`` bits every ``cadence.MAP_PERIOD_S``; a peer's snapshot adds
the cells on fire there and not here, unless this UAV's own camera saw them after the
snapshot was taken. A snapshot adds only cells next to the fire this UAV *knows* -- within
the augmentation kernel of the cells its own camera or a peer's delta put on fire, not of
cells an earlier snapshot added (hearsay, until its own camera sees them) -- and at most
``max_cells`` of them. So snapshots cannot crawl: whatever peers' snapshots claim, they
add at most one augmentation ring around the known fire (docs/security.md). Pure: no I/O.
"""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

from fmon.core.fire_map import FireMaps
from fmon.core.grid import TiledCells
from fmon.core.messages import MapSnapshot, MessageError, bits_digest, cells_only_in


class MapSync:
    """One UAV's side of the snapshots: its own, packed once per map version, and the
    repair of its map from its peers'."""

    def __init__(self, uav: int, maps: FireMaps, seen_t: TiledCells, max_cells: int) -> None:
        """``seen_t``: when this UAV's camera last saw each cell (kept by the brain);
        ``max_cells``: the most cells one snapshot may add."""
        self.uav, self.maps, self._seen_t, self.max_cells = uav, maps, seen_t, max_cells
        self.refused = 0  #: cells peers' snapshots offered beyond the bounds
        self.repaired = 0  #: cells added from peers' snapshots (deltas this UAV missed)
        #: ``pack_map`` of the fire map at ``_packed_version``, and its digest once a
        #: snapshot has needed it (None until then)
        self._packed_bits = b""
        self._packed_digest: str | None = None
        self._packed_version = -1
        #: the cells added from snapshots (hearsay) and when, until this UAV's own camera
        #: sees them: a few cells at most (a snapshot adds only what deltas missed), so a
        #: dict, not two whole-grid maps per UAV; times float32-rounded, as ``seen_t``
        self._hearsay: dict[int, np.float32] = {}

    def repair(self, snap: MapSnapshot) -> None:
        """Close the gap of a lost fire delta (the paper's sec. 7) from a peer's whole map.

        Fire only spreads (a cell burning or burned stays fire), so a cell on fire in the
        peer's map and not in ours is a delta we missed -- unless our own camera saw that
        cell after the snapshot was taken: then our eyes win. Our own corrections the peer
        missed reach it the same way when it reads our snapshot.
        """
        if snap.uav == self.uav:
            return
        ours = self._packed()
        if snap.digest == self._packed_digest:
            return  # the usual case: our map's digest, no 212 KB compare (a false digest
            # only loses the repair this snapshot would have made)
        if snap.bits == ours:
            return  # the same map
        try:
            ids = cells_only_in(snap.bits, ours, self.maps.grid.size)
        except MessageError:
            return  # a map for another grid: another mission's message
        ids = ids[self._seen_t[ids] < np.float32(snap.t)]
        near = ids[self._near_known_fire()[ids]][: self.max_cells]
        self.refused += int(ids.size - near.size)
        ids = near
        if ids.size:
            added = self.maps.apply(ids, ())[0]
            self.repaired += int(added.size)
            at = np.float32(snap.t)
            self._hearsay.update(dict.fromkeys(added.tolist(), at))

    def _near_known_fire(self) -> npt.NDArray[np.bool_]:
        """Cells within the augmentation kernel of the fire this UAV knows first-hand or
        from deltas (flat). The augmentation map itself while no hearsay is held."""
        if not self._hearsay:
            return self.maps.augmentation.reshape(-1)
        ids = np.fromiter(self._hearsay, np.int64, len(self._hearsay))
        at = np.fromiter(self._hearsay.values(), np.float32, ids.size)
        seen = self._seen_t[ids] >= at  # seen since: its own now
        for cell in ids[seen].tolist():
            del self._hearsay[cell]
        if not self._hearsay:
            return self.maps.augmentation.reshape(-1)
        known = self.maps.fire.reshape(-1).copy()
        known[ids[~seen]] = False
        shape = self.maps.grid.shape
        kernel = self.maps.kernels.augmentation
        near = cv2.dilate(known.reshape(shape).astype(np.uint8), kernel, borderValue=0)
        return near.reshape(-1).astype(bool)

    def _packed(self) -> bytes:
        """This UAV's fire map as ``pack_map`` bits, packed once per map version."""
        if self._packed_version != self.maps.version:
            self._packed_bits, self._packed_digest = self.maps.packed_bits(), None
            self._packed_version = self.maps.version
        return self._packed_bits

    def snapshot(self, t: float) -> MapSnapshot:
        """This UAV's whole fire map, for peers' repair and the inaccuracy metric."""
        bits = self._packed()
        if self._packed_digest is None:
            self._packed_digest = bits_digest(bits)
        return MapSnapshot(
            uav=self.uav, seq=int(t * 1000), t=t, bits=bits,
            cells=int(self.maps.fire_cells), digest=self._packed_digest,
        )  # fmt: skip
