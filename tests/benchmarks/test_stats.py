"""The benchmark's confidence interval of a median (benchmarks/stats.py)."""

import random

import pytest

from benchmarks.stats import median_ci


def test_order_statistics_of_the_textbook_table():
    # P(Binomial(10, 1/2) <= 1) = 11/1024 <= 0.025 < P(<= 2) = 56/1024: x(2) and x(9)
    assert median_ci([float(v) for v in range(1, 11)]) == (2.0, 9.0, 1 - 22 / 1024)
    # n = 12: P(<= 2) = 79/4096 <= 0.025 < P(<= 3) = 299/4096: x(3) and x(10)
    assert median_ci(list(range(1, 13))) == (3, 10, 1 - 158 / 4096)
    # n = 16, the benchmark's rounds: P(<= 3) = 697/65536 <= 0.025 < P(<= 4) = 2517/65536
    assert median_ci(list(range(1, 17))) == (4, 13, 1 - 1394 / 65536)
    # n = 20: x(6) and x(15), as tabulated
    assert median_ci(list(range(1, 21)))[:2] == (6, 15)


def test_lower_level_narrows_and_order_does_not_matter():
    values = list(range(1, 11))
    random.Random(3).shuffle(values)
    # level 0.5: P(<= 3) = 176/1024 <= 0.25 < P(<= 4) = 386/1024: x(4) and x(7)
    assert median_ci(values, level=0.5) == (4, 7, 1 - 352 / 1024)


def test_too_few_values_give_the_whole_range():
    assert median_ci([5.0, -1.0, 3.0, 9.0, 0.0]) == (-1.0, 9.0, 1 - 2 / 32)  # 1/32 > 0.025
    assert median_ci(list(range(8))) == (0, 7, 1 - 2 / 256)  # 9/256 > 0.025: x(1), x(8)
    assert median_ci([2.5]) == (2.5, 2.5, 0.0)
    assert median_ci([1.0, 2.0]) == (1.0, 2.0, 0.5)
    with pytest.raises(ValueError):
        median_ci([])
