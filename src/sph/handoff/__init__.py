"""Section 2.2 of Sevecek et al. (2017): the hand-off of SPH particles to solid spheres.

- :mod:`~sph.handoff.bodies`: the spheres (``Bodies``) and their radius, Eq. (12);
- :mod:`~sph.handoff.contacts`: the contact rules, shared with the N-body phase, and the
  one-pass merging of the initial contacts;
- :mod:`~sph.handoff.spheres`: the hand-off itself, its three conditions and its file;
- :mod:`~sph.handoff.diagnostics`: whether a state's ejecta can reaccumulate (energy partition,
  neighbour binding), for any SPH state, ours or a reference's.
"""
from sph.handoff.bodies import G_SI, Bodies, sphere_radius
from sph.handoff.contacts import CONTACT_RULES, RULE_CODES, contact_pairs, merge_contacts
from sph.handoff.spheres import (BASALT_U_CV, HandoffCondition, HandoffResult, HandoffSettings, HandoffWarning,
                                 Vapour, handoff, handoff_conditions, read_handoff, write_handoff)

__all__ = ["BASALT_U_CV", "CONTACT_RULES", "G_SI", "RULE_CODES", "Bodies", "HandoffCondition", "HandoffResult",
           "HandoffSettings", "HandoffWarning", "Vapour", "contact_pairs", "handoff", "handoff_conditions",
           "merge_contacts", "read_handoff", "sphere_radius", "write_handoff"]
