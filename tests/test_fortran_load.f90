! egk_f_ensemble_load (module egk) against the ensemble it was written from: a fitted 4x4x4 grid exported
! as a kernel CSV and loaded back for the same points gives every field the file holds bit for bit; a
! missing file is EGK_ERROR_IO with a message naming it and leaves the ensemble c_null_ptr.
!
!   test_fortran_load FOLDER   (writes FOLDER/fortran_load.csv)
program test_fortran_load
  use, intrinsic :: iso_c_binding
  use egk
  implicit none
  integer, parameter :: n = 64
  real(c_double), target :: xyz(3, n), values(n)
  type(c_ptr) :: context, fitted, loaded
  type(egk_fit_options_t), target :: options
  type(egk_load_options_t) :: load
  type(egk_kernel_t) :: a, b
  integer(c_int) :: status
  integer(c_size_t) :: count, i
  integer :: p, q, r, m, failures
  character(len=1024) :: folder
  character(len=1100) :: path

  if (command_argument_count() < 1) stop 'usage: test_fortran_load FOLDER'
  call get_command_argument(1, folder)
  path = trim(folder) // '/fortran_load.csv' ! fixed length: nothing for a leak checker to find at exit
  failures = 0
  status = egk_load_options_default(load)
  if (load%struct_size /= c_sizeof(load)) call fail('egk_load_options_t differs from egk_load_options')

  m = 0
  do r = 0, 3
    do q = 0, 3
      do p = 0, 3
        m = m + 1
        xyz(:, m) = [real(p, c_double) + 0.1_c_double * sin(real(q + r, c_double)), real(q, c_double), &
                     real(r, c_double) + 0.05_c_double * real(p, c_double)]
        values(m) = xyz(1, m) + 2.0_c_double * xyz(3, m)
      end do
    end do
  end do
  status = egk_context_create(context)
  status = egk_context_set_points(context, xyz(1, :), xyz(2, :), xyz(3, :), int(n, c_size_t), 0_c_size_t, &
                                  EGK_ARRAY_COPY)
  status = egk_context_set_values(context, values, int(n, c_size_t), 0_c_size_t, EGK_ARRAY_COPY)
  status = egk_context_set_structured(context, 4_c_size_t, 4_c_size_t, 4_c_size_t)
  status = egk_fit_options_default(options)
  options%threads = 1
  status = egk_fit(context, options, fitted)
  if (status /= EGK_OK) call fail('fit: ' // egk_f_last_error())
  status = egk_f_export_file(fitted, path)
  if (status /= EGK_OK) call fail('export: ' // egk_f_last_error())

  status = egk_f_ensemble_load(context, path, loaded, options, format='csv')
  if (status /= EGK_OK) call fail('load: ' // egk_f_last_error())
  status = egk_ensemble_count(loaded, count)
  if (count /= n) call fail('the loaded ensemble has another count')
  do i = 0, count - 1
    a%struct_size = c_sizeof(a)
    b%struct_size = c_sizeof(b)
    status = egk_ensemble_get_kernel(fitted, i, a)
    status = egk_ensemble_get_kernel(loaded, i, b)
    if (any(a%center /= b%center) .or. a%value /= b%value .or. any(a%rotation /= b%rotation) .or. &
        any(a%axes /= b%axes) .or. a%energy /= b%energy .or. a%flags /= b%flags .or. &
        a%amplitude /= b%amplitude .or. a%coefficient /= b%coefficient .or. any(a%gradient /= b%gradient)) &
      call fail('a kernel read back differs')
  end do
  call egk_ensemble_release(loaded)

  loaded = c_loc(options) ! must become c_null_ptr
  status = egk_f_ensemble_load(context, trim(folder) // '/missing.csv', loaded)
  if (status /= EGK_ERROR_IO .or. c_associated(loaded) .or. index(egk_f_last_error(), 'missing.csv') == 0) &
    call fail('a missing file was not refused as it should be: ' // egk_f_last_error())

  call egk_ensemble_release(fitted)
  call egk_context_release(context)
  if (failures > 0) stop 1
  print '(a, i0, a)', 'egk_f_ensemble_load: ', n, ' kernels read back bit for bit; 1 passed, 0 failed'

contains

  subroutine fail(message)
    character(len=*), intent(in) :: message
    print '(a)', 'FAIL: ' // message
    failures = failures + 1
  end subroutine

end program
