"""pine identify: MMG coefficients from force labels, bootstrap intervals, validation maneuvers predicted."""

from pipelines import entry

main = entry("identify")

if __name__ == "__main__":
    main()
