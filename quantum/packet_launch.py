"""The initial state of an evolution: one Gaussian packet or a coherent superposition
(:mod:`~curvedspin.quantum.superposition`), checked for clearance from the walls, with the
superposition's JSON and npz records; shared by the bundle and the exact propagations of
:func:`~curvedspin.quantum.packet_evolution.evolve_packet`."""

from __future__ import annotations

from curvedspin.classical.errors import InputError

__all__ = ["superposition_asked", "packet_centres", "launch", "superposition_records"]


def superposition_asked(packets, reference, at, width):
    """The :class:`~.superposition.PacketSuperposition` asked for (``packets``: one, or
    PacketSpecs/mappings anchored at ``reference``), or None for one packet (``at`` and
    ``width``); giving both forms is refused."""
    if packets is None:
        if reference is not None:
            raise InputError("reference anchors a superposition: give packets",
                             params=("reference",))
        return None
    from .superposition import PacketSuperposition

    if at is not None or width is not None:
        raise InputError("give packets or one packet's at and width, not both",
                         params=("packets", "at", "width"))
    if isinstance(packets, PacketSuperposition):
        if reference is not None:
            raise InputError("the superposition carries its reference: do not give it again",
                             params=("reference",))
        return packets
    return PacketSuperposition(tuple(packets), reference)


def packet_centres(sup, at) -> list:
    """The centres to check: every packet's, or the one ``at``."""
    return [at] if sup is None else [p.at for p in sup.packets]


def launch(bundle, manifold, spin, at, heading, wavenumber, width, *, fields, hbar,
           packets=None):
    """The initial state on the bundle and the superposition's records (None for one
    packet): the clearance of every packet from the bundle's Dirichlet nodes is checked."""
    from .packets import gaussian_packet

    if packets is None:
        return gaussian_packet(bundle, manifold, spin, at, heading, wavenumber, width,
                               fields=fields, hbar=hbar), None
    from .packet_specs import check_packet_clearance
    from .superposition import dirichlet_distances

    check_packet_clearance(packets.packets, dirichlet_distances(bundle, packets.packets,
                                                                manifold))
    anchors = packets.anchors(manifold, spin, bundle)    # one geodesic per packet: once
    psi = packets.on_bundle(bundle, manifold, spin, fields=fields, hbar=hbar, anchors=anchors)
    return psi, (packets.to_dict(anchors), packets.arrays(anchors))


def superposition_records(data: dict, records) -> dict:
    """A superposition's JSON record (returned) and npz arrays (into ``data``)."""
    if records is None:
        return {}
    data.update(records[1])
    return {"packets": records[0]}

