"""Ground-truth contact state of the sim station, read from SceneGraph and the contact results.

This is a cheat system: nothing that must also run on hardware may read it. Its
``contact_frames`` output follows the same contract as the tactile estimator that replaces it.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import QueryObject
from pydrake.multibody.plant import ContactResults
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

from pinch_drake import contact_frames


class ContactTruth(LeafSystem):
    """Contact frames, points, forces and distances of the two fingertips on the object.

    Input ports: ``query_object``, ``contact_results``. Output ports (finger 1 first, hand frame):
    ``contact_frames`` [t_x1, t_y1, t_x2, t_y2], with n_z the closest-point normal from the tip
    centre into the object; ``contact_forces`` [f_1; f_2], the total force each tip applies to the
    object; ``contact_points`` [c_1; c_2], the force-weighted centroid of each tip's contact
    patches (the closest point on the object when a tip is not touching); ``signed_distance``
    [d_1, d_2]; ``contact_normal_forces`` [f_n1, f_n2], the part of each tip's force along the
    contact normals of the contact results themselves (the rest of ``contact_forces`` is friction). ``finger_y``: each finger's base y axis in the hand frame (hand.Hand.finger_y),
    from which t_y is projected.
    """

    def __init__(self, tip_geometries, object_geometry, finger_y):
        super().__init__()
        self._tips = tuple(tip_geometries)
        self._finger_y = tuple(finger_y)
        self._object = object_geometry
        self._query = self.DeclareAbstractInputPort(
            "query_object", AbstractValue.Make(QueryObject()))
        self._results = self.DeclareAbstractInputPort(
            "contact_results", AbstractValue.Make(ContactResults()))
        empty = AbstractValue.Make(()).Clone
        self._closest = self.DeclareCacheEntry(
            "closest_points", ValueProducer(allocate=empty, calc=self._calc_closest),
            {self._query.ticket()})
        self._patches = self.DeclareCacheEntry(
            "contact_patches", ValueProducer(allocate=empty, calc=self._calc_patches),
            {self._results.ticket()})
        closest, patches = {self._closest.ticket()}, {self._patches.ticket()}
        self.DeclareVectorOutputPort("contact_frames", 12, self._calc_frames, closest)
        self.DeclareVectorOutputPort("signed_distance", 2, self._calc_distance, closest)
        self.DeclareVectorOutputPort("contact_forces", 6, self._calc_forces, patches)
        self.DeclareVectorOutputPort("contact_points", 6, self._calc_points, closest | patches)
        self.DeclareVectorOutputPort("contact_normal_forces", 2, self._calc_normal_forces, patches)

    def _calc_closest(self, context, value) -> None:
        """Per tip: (n_z, signed distance, closest point on the object in the hand frame)."""
        query = self._query.Eval(context)
        X_WO = query.GetPoseInWorld(self._object)
        R_WO, p_WO = X_WO.rotation().matrix(), X_WO.translation()
        out = []
        for tip in self._tips:
            pair = query.ComputeSignedDistancePairClosestPoints(tip, self._object)
            # nhat_BA_W points out of B towards A; n_z points from the tip into the object.
            if pair.id_A == tip:
                n_z, p_object = -pair.nhat_BA_W, pair.p_BCb
            else:
                n_z, p_object = pair.nhat_BA_W, pair.p_ACa
            out.append((n_z, pair.distance, R_WO @ p_object + p_WO))
        value.set_value(tuple(out))

    def _calc_patches(self, context, value) -> None:
        """Per tip: (total force on the object, force-weighted sum of points, force weight,
        normal force)."""
        results = self._results.Eval(context)
        finger_of = {tip: i for i, tip in enumerate(self._tips)}
        force = [np.zeros(3), np.zeros(3)]
        point_sum = [np.zeros(3), np.zeros(3)]
        weight = [0.0, 0.0]
        normal = [0.0, 0.0]

        def add(id_on, id_other, f_on_body, point, n_on_body):
            """f_on_body acts on the body of geometry id_on, pushed along the unit normal
            n_on_body."""
            if self._object not in (id_on, id_other):
                return
            tip = id_other if id_on == self._object else id_on
            if tip not in finger_of:
                return
            i = finger_of[tip]
            f = f_on_body if id_on == self._object else -f_on_body
            w = np.linalg.norm(f)
            normal[i] += f_on_body @ n_on_body
            force[i] += f
            point_sum[i] += w * point
            weight[i] += w

        for k in range(results.num_hydroelastic_contacts()):
            info = results.hydroelastic_contact_info(k)
            surface = info.contact_surface()
            # F_Ac_W acts on the body of geometry M, at the centroid of the contact surface;
            # the face normals point out of N into M.
            n = sum(surface.area(f) * surface.face_normal(f) for f in range(surface.num_faces()))
            add(surface.id_M(), surface.id_N(), info.F_Ac_W().translational(), surface.centroid(),
                n / np.linalg.norm(n))
        for k in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(k)
            pair = info.point_pair()
            # contact_force() acts on the body of geometry B; nhat_BA_W points from B into A.
            add(pair.id_B, pair.id_A, info.contact_force(), info.contact_point(), -pair.nhat_BA_W)
        value.set_value((force, point_sum, weight, normal))

    def _calc_frames(self, context, output: BasicVector) -> None:
        (n1, _, _), (n2, _, _) = self._closest.Eval(context)
        y1, y2 = self._finger_y
        output.SetFromVector(contact_frames.pack(*contact_frames.tangents_from_normal(n1, y1),
                                                 *contact_frames.tangents_from_normal(n2, y2)))

    def _calc_distance(self, context, output: BasicVector) -> None:
        output.SetFromVector([d for _, d, _ in self._closest.Eval(context)])

    def _calc_forces(self, context, output: BasicVector) -> None:
        force, _, _, _ = self._patches.Eval(context)
        output.SetFromVector(np.concatenate(force))

    def _calc_points(self, context, output: BasicVector) -> None:
        _, point_sum, weight, _ = self._patches.Eval(context)
        closest = self._closest.Eval(context)
        points = [point_sum[i] / weight[i] if weight[i] > 0 else closest[i][2] for i in range(2)]
        output.SetFromVector(np.concatenate(points))

    def _calc_normal_forces(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._patches.Eval(context)[3])
