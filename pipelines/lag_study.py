"""pine lag-study: real-time PINE against the fixed-lag smoother of each lag."""

from pipelines import entry

main = entry("lag_study")

if __name__ == "__main__":
    main()
