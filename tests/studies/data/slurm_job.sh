#!/usr/bin/env bash

#SBATCH -J dask-worker
#SBATCH -p normal
#SBATCH -A suspension
#SBATCH -n 1
#SBATCH --cpus-per-task=1
#SBATCH --mem=4G
#SBATCH -t 02:00:00
#SBATCH --exclusive

python3 -m distributed.cli.dask_worker tcp://SCHEDULER:8786 --name semiactive-sweep --nthreads 1 --memory-limit 3.73GiB --nanny --death-timeout 60
