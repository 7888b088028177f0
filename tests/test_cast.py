"""The one rule of who is filmed (spec v3 section 9): the couple protocol films every (fresh)
performer, any other the lead alone; everyone is seen by the guard either way."""

from __future__ import annotations

import numpy as np

from dronecine.cast import Cast, everyone
from dronecine.config import EpisodeConfig
from dronecine.records import Observation, VehicleState


def _bodies(k: int) -> np.ndarray:
    """``k`` bodies of 13 joints, body ``i``'s joints all at x = i (so a row tells whose it is)."""
    return np.concatenate([np.full((13, 3), float(i)) for i in range(k)])


def test_the_couple_protocol_films_every_performer_and_the_solo_one_the_lead():
    three = _bodies(3)
    assert Cast.of(3, films_couple=True).filmed(three).shape == (39, 3)
    lead = Cast.of(3, films_couple=False).filmed(three)
    assert lead.shape == (13, 3) and np.all(lead == 0.0)
    assert Cast.of(1, films_couple=True) == Cast(1, False)  # one performer is no couple
    assert [Cast.of(k, c).bodies for k, c in ((1, True), (2, True), (3, True), (3, False))] == [1, 2, 3, 1]


def test_a_performer_who_is_not_fresh_is_not_filmed_but_is_everyone():
    three = _bodies(3)
    filmed = Cast.of(3, True).filmed(three, fresh=np.array([False, True]))
    assert sorted(set(filmed[:, 0])) == [0.0, 2.0]  # the lead and the third; the second went stale
    obs = Observation(0.0, three[:13], VehicleState(0.0, np.zeros(3), np.zeros(3), 0.0),
                      others=three[13:].reshape(2, 13, 3), couple=True, fresh=np.array([False, True]))
    np.testing.assert_array_equal(obs.filmed, filmed)
    np.testing.assert_array_equal(obs.everyone, three)


def test_a_method_blind_to_partners_films_the_lead_of_a_couple():
    """``paper-lead`` is the solo protocol by definition (EpisodeConfig.films_couple)."""
    for method, films in (("paper", True), ("paper-lead", False)):
        cfg = EpisodeConfig(method=method, subject="couple")
        assert Cast.of(2, cfg.films_couple).couple is films


def test_everyone_is_the_lead_then_the_others():
    lead, others = np.zeros((13, 3)), np.ones((2, 13, 3))
    got = everyone(lead, others)
    assert got.shape == (39, 3) and np.all(got[:13] == 0) and np.all(got[13:] == 1)
    assert everyone(lead, None) is lead
